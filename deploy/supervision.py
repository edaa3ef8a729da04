"""The launcher's restart budget: pure (told the times, answers what to do), per the graph's restart policies."""

from __future__ import annotations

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
