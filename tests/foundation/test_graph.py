"""The graph file declares the dataflow of docs/architecture.md once."""

import pytest

from services.runtime.graph import GraphError, load_graph


def test_graph_matches_the_design_dataflow():
    g = load_graph()
    assert set(g.services) == {"world", "perception", "estimator", "planner", "capture"}
    assert g.services["perception"].trigger.name == "world/camera"
    assert {i.name for i in g.services["world"].subscribes} == {
        "planner/wheel_cmd",
        "capture/arm_cmd",
        "perception/pan_tilt_cmd",
    }
    assert g.publisher_of("estimate") == "estimator"
    lags = {i.name: i.lag for i in g.services["perception"].subscribes}
    assert lags == {"world/camera": 0, "estimator/estimate": 1}  # the one feedback edge of the cycle
    for spec in g.services.values():
        for inp in spec.subscribes:
            assert inp.topic in g.services[inp.publisher].publishes
        assert "truth" not in {i.topic for i in spec.subscribes}  # no service reads ground truth


def test_fault_keys_are_checked_against_subscriptions():
    g = load_graph()
    assert g.check_fault_key("estimator/detection") is None
    assert "does not subscribe" in g.check_fault_key("estimator/camera")
    assert "no service" in g.check_fault_key("robot/detection")


def test_lagged_must_be_a_subscription(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text(
        '[services.world]\nmodule = "sim.node"\npublishes = ["clock"]\nsubscribes = ["planner/wheel_cmd"]\n'
        'lagged = ["planner/plan"]\n'
    )
    with pytest.raises(GraphError, match="lagged"):
        load_graph(p)


def test_bad_graph(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text('[services.world]\nmodule = "sim.node"\npublishes = ["teleport"]\nsubscribes = []\n')
    with pytest.raises(GraphError, match="teleport"):
        load_graph(p)
