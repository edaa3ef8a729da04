"""A planner's solve steps off the tick, so the tick's command never waits for the solver.

A planner that can (``solve_off_tick``: ``moving``, its IPOPT step and its fallback's search; ``intercept``, its
search for the earliest capture) leaves each tick's solve inputs behind; this worker thread takes the newest
(``take_solve``) under the lock the ticks hold, runs it outside (``run_solve``; IPOPT releases the GIL: the tick
thread woke within 1.9 ms at p99 while solves ran, measured; the Python search shares it in switch intervals,
set short in realtime) and commits the result under the lock again (``commit_solve``), for the next tick. One
step per tick; a tick tracks the plan finished since the tick before.

Realtime: a tick drives whatever plan is committed when it runs. Lockstep (``[planner] lockstep_solve =
"off_tick"``, the default; ``"in_tick"`` keeps the steps in the tick, without this worker): the next tick waits for
the commit (``wait``), so a tick always drives the plan solved from the tick before, however fast the machine:
one seed, one report, and the solve overlaps the world's next physics step and the rest of the chain instead of
lying on it (docs/planner.md "Solves off the tick").

A solve step that raises is counted, logged once and skipped: the plan then goes stale and the planner's
fallback drives, as after a failed solve.
"""

from __future__ import annotations

import logging
import sys
import threading

log = logging.getLogger(__name__)

SWITCH_INTERVAL_S = 0.0005  # a tick waits at most this for the GIL while the worker runs Python (default 5 ms)


class SolveWorker:
    def __init__(self, planner, lock: threading.Lock, lockstep: bool = False):
        """``lockstep``: the next tick waits for the step this tick left (``wait``), so every step is taken and
        committed between the same two ticks whatever the machine's speed: one seed, one report."""
        self.planner, self.lock, self.lockstep = planner, lock, lockstep
        self.errors = 0
        self._idle = threading.Event()
        self._idle.set()
        planner.solve_off_tick = True
        self._switch_interval = sys.getswitchinterval()  # given back by close()
        if not lockstep:  # lockstep: the tick waits for the step anyway
            sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._wake, self._stopping = threading.Event(), False
        self._thread = threading.Thread(target=self._loop, name="solve", daemon=True)
        self._thread.start()

    def poke(self) -> None:
        """A tick has left its inputs: solve them (the newest, if the worker is behind)."""
        if self.lockstep:
            self._idle.clear()
        self._wake.set()

    def wait(self) -> None:
        """Lockstep: return once the step the last tick left is committed (at once in realtime)."""
        if self.lockstep:
            self._idle.wait()

    def close(self) -> None:
        self._stopping = True
        self._wake.set()
        self._thread.join(timeout=5.0)
        sys.setswitchinterval(self._switch_interval)

    def _loop(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            if self._stopping:
                self._idle.set()
                return
            try:
                self._step()
            except Exception:  # one bad solve must not end the planning
                self.errors += 1
                if self.errors == 1:
                    log.exception("solve step failed (counted; later failures are not logged)")
            finally:
                self._idle.set()

    def _step(self) -> None:
        with self.lock:
            job = self.planner.take_solve()
        if job is None:
            return
        result = self.planner.run_solve(job)
        with self.lock:
            self.planner.commit_solve(job, result)
