"""A Node's receiving half without zenoh: its raw queue, gates and counters, as ``Node.__init__`` sets them."""

from __future__ import annotations

import itertools
import queue
import threading
from collections import defaultdict
from types import SimpleNamespace

from services.runtime.faults import FaultGate
from services.runtime.node import MAX_QUEUED, Node
from services.runtime.timing import StepTiming


def bare_node(topics: tuple[str, ...], lockstep: bool = False, service: str = "world", tick_s: float = 0.05) -> Node:
    node = Node.__new__(Node)
    node.stop, node.lockstep, node.tick_s = threading.Event(), lockstep, tick_s
    node.ctx = SimpleNamespace(service=service)
    node._queue, node._held, node._seq = queue.Queue(maxsize=MAX_QUEUED), [], itertools.count()
    node._arrived, node._joining, node._first = defaultdict(set), 0, 0
    node._inputs, node._lag = set(topics), dict.fromkeys(topics, 0)
    node.received, node.rejected = dict.fromkeys(topics, 0), dict.fromkeys(topics, 0)
    node.rejected_from, node.shed, node.stale = defaultdict(int), defaultdict(int), defaultdict(int)
    node.rejoined_at = -1
    node.gates = {t: FaultGate(0, service, t) for t in topics}
    node._logged_rejects = set()
    node._last_outputs, node.published, node.last_tick, node.steps = {}, {}, -1, 0
    node._pubs = {}
    node.timing = StepTiming()
    return node
