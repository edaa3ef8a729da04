"""Restart policies (deploy/graph.toml) and the launcher's restart budget."""

import pytest

from deploy.supervision import RestartBudget
from services.runtime.graph import GraphError, RestartPolicy, load_graph


def test_on_failure_grants_max_restarts_per_window_with_doubling_backoff():
    budget = RestartBudget(RestartPolicy("on-failure", max_restarts=3, window_s=60.0, backoff_s=0.5))
    assert [budget.grant(t) for t in (0.0, 1.0, 2.0, 3.0)] == [0.5, 1.0, 2.0, None]
    assert budget.grant(61.5) == 1.0  # the restart at 0 s has left the window; two remain in it
    assert budget.count == 4


def test_never_grants_nothing():
    assert RestartBudget(RestartPolicy("never")).grant(0.0) is None


def test_the_graph_declares_who_restarts():
    graph = load_graph()
    assert graph.services["world"].restart.policy == "never"  # it owns the clock and the physics
    assert {n for n, s in graph.services.items() if s.restart.policy == "on-failure"} == {
        "perception", "estimator", "planner", "capture"}  # fmt: skip


@pytest.mark.parametrize(("line", "fragment"), [('restart = "always"', "never' or 'on-failure"),
                                                ("max_restarts = -1", "max_restarts"),
                                                ("restart_backoff_s = 1e9", "backoff_s")])  # fmt: skip
def test_bad_policies_name_the_service(tmp_path, line, fragment):
    from services.runtime.graph import GRAPH_FILE

    text = GRAPH_FILE.read_text()
    head, planner = text.split("[services.planner]\n")
    key = line.split(" = ")[0]
    old = next(row for row in planner.splitlines() if row.startswith(f"{key} = "))
    text = head + "[services.planner]\n" + planner.replace(old, line, 1)
    path = tmp_path / "graph.toml"
    path.write_text(text)
    with pytest.raises(GraphError, match=rf"services\.planner\.restart: .*{fragment}"):
        load_graph(path)
