"""How late a command link is: a running estimate from what the world reports it applied (docs/latency.md).

The world says, in each RobotState, the stamp of the command it is applying (when its sender sent it) and the sim
time it began applying it; the difference is that link's latency. The estimate is the median of the last
``window`` distinct samples: robust to a jittered or duplicated command, and it follows a link whose delay
changes within a window. It needs no configuration, so it works the same in lockstep, in realtime and across
hosts. Pure: samples in, seconds out.
"""

from __future__ import annotations

import math
from collections import deque
from statistics import median


class LinkLatency:
    def __init__(self, window: int = 21):
        self._samples: deque[float] = deque(maxlen=window)
        self._last: tuple[float, float] | None = None

    def observe(self, sent: float | None, applied: float | None) -> None:
        """One report: the applied command's own stamp and when it was applied (either None: nothing yet)."""
        if sent is None or applied is None or not (math.isfinite(sent) and math.isfinite(applied)):
            return
        if (sent, applied) == self._last:
            return  # the same command still applied: one sample per command
        self._last = (sent, applied)
        self._samples.append(max(0.0, applied - sent))

    @property
    def seconds(self) -> float:
        """The latency estimate; 0 before the first report."""
        return median(self._samples) if self._samples else 0.0
