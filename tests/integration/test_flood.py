"""A 10k msg/s flood of well-formed and malformed messages on a running lockstep episode's input topics (issue 17):
every message is processed or counted by every receiver of its topic, and the world's memory stays bounded."""

from __future__ import annotations

import pytest

from deploy.flood import flood_episode

from .conftest import processes_with

pytestmark = [pytest.mark.slow, pytest.mark.alone]


def test_every_flooded_message_is_processed_or_counted(tmp_path):
    out = tmp_path / "flood"
    result = flood_episode(out, rate=10_000, seconds=1.0, time_limit=8.0)
    print("\n".join(result.lines()))
    assert result.status == 0, result.report.get("end_reason")
    assert sum(result.sent.values()) == 10_000
    assert sorted(result.sent) == ["arm_cmd", "camera", "detection", "estimate", "pan_tilt_cmd", "plan", "robot_state",
                                   "wheel_cmd"]  # every service input of deploy/graph.toml  # fmt: skip
    assert result.uncounted and not any(result.uncounted.values()), result.uncounted
    for topics in result.accounted.values():
        for topic, counts in topics.items():  # every kind of message met its counter
            # three of the six kinds, sent in turn, cannot decode (garbage, truncated, a bad tick)
            assert counts["rejected"] >= 3 * (result.sent[topic] // 6) and counts["shed"] and counts["stale"], counts
    assert all(result.recorded[t] >= n for t, n in result.sent.items())  # the router heard them all
    before, after = result.world_rss_mb
    assert after - before < 50, result.world_rss_mb  # bounded queues: on main 300k commands grew it by 220 MB
    assert result.report["ticks"] == 161  # the episode ran to its end
    assert not processes_with(str(out))
