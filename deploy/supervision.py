"""Supervising child processes: the launcher's restart budget, pure (told the times, answers what to do), per the
graph's restart policies; and the child's side of "no process outlives its parent"."""

from __future__ import annotations

import ctypes
import signal
from dataclasses import dataclass, field

from services.runtime.graph import RestartPolicy


@dataclass
class RestartBudget:
    """Restarts of one service: may it be restarted after dying at ``now``, and after how long a backoff?"""

    policy: RestartPolicy
    times: list[float] = field(default_factory=list)  # when each restart was granted

    def grant(self, now: float) -> float | None:
        """The backoff before restarting a service that died at ``now``, or None when the policy refuses
        (``never``, or ``max_restarts`` already used within ``window_s``)."""
        if self.policy.policy != "on-failure":
            return None
        recent = [t for t in self.times if now - t < self.policy.window_s]
        if len(recent) >= self.policy.max_restarts:
            return None
        self.times.append(now)
        return self.policy.backoff_s * 2.0 ** len(recent)

    @property
    def count(self) -> int:
        return len(self.times)


def die_with_parent() -> None:
    """In the child (a ``preexec_fn``): get SIGTERM when the thread that started it ends (its parent died), so no
    service outlives its run and no episode outlives its bench or its Dask worker."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass
