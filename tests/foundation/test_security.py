"""Secured mode's router, as the launcher builds it: mutual TLS and the graph's access control (issue 17)."""

from __future__ import annotations

import time

import pytest
import zenoh

from deploy.security import access_control, as_tls, make_credentials, san_hosts
from messages import stats_key, topic_key
from services.runtime.graph import load_graph
from services.runtime.session import TlsFiles, ZenohSettings, free_tcp_port, open_session

RUN = "rsec"


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    """A secured router on loopback with this run's policy, and the run's credentials."""
    import json

    graph = load_graph()
    creds = make_credentials(tmp_path_factory.mktemp("tls"), list(graph.services), san_hosts([]))
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    router = open_session(ZenohSettings(mode="router", listen=(endpoint,), tls=creds.router,
                                        access_control=json.dumps(access_control(graph, RUN))))  # fmt: skip
    yield router, endpoint, creds
    router.close()


def _client(endpoint: str, tls: TlsFiles | None):
    return open_session(ZenohSettings(mode="client", connect=(endpoint,), tls=tls))


def _wait_for(items: list, n: int, timeout: float = 3.0) -> list:
    deadline = time.monotonic() + timeout
    while len(items) < n and time.monotonic() < deadline:
        time.sleep(0.02)
    return items


def test_a_session_without_a_certificate_of_this_run_cannot_connect(secured, tmp_path):
    _, endpoint, creds = secured
    with pytest.raises(zenoh.ZError):
        _client(endpoint.replace("tls/", "tcp/"), None)  # plain TCP to the TLS port
    no_cert = tmp_path / "none.pem"
    no_cert.write_text("")
    with pytest.raises((zenoh.ZError, ValueError)):
        _client(endpoint, TlsFiles(ca=str(creds.ca), cert=str(no_cert), key=str(no_cert)))
    other = make_credentials(tmp_path / "other-run", ["planner"], san_hosts([]))  # a valid cert of another CA
    with pytest.raises(zenoh.ZError):
        _client(endpoint, TlsFiles(ca=str(creds.ca), cert=other.services["planner"].cert,
                                   key=other.services["planner"].key))  # fmt: skip


def test_the_planners_certificate_cannot_put_world_event_or_read_the_camera(secured):
    router, endpoint, creds = secured
    heard: list[str] = []
    sub = router.declare_subscriber(f"capture/{RUN}/**", lambda s: heard.append(str(s.key_expr)))
    planner = _client(endpoint, creds.services["planner"])
    try:
        seen: list[str] = []
        for topic in ("camera", "robot_state"):
            planner.declare_subscriber(topic_key(RUN, "world", topic), lambda s: seen.append(str(s.key_expr)))
        time.sleep(0.3)
        planner.put(topic_key(RUN, "world", "event"), b"forged capture")
        planner.put(topic_key(RUN, "world", "robot_state"), b"forged state")
        planner.put(topic_key(RUN, "estimator", "estimate"), b"forged estimate")
        planner.put(topic_key(RUN, "planner", "wheel_cmd"), b"its own")
        router.put(topic_key(RUN, "world", "camera"), b"frame")
        router.put(topic_key(RUN, "world", "robot_state"), b"state")
        _wait_for(heard, 3)
        _wait_for(seen, 1)
        time.sleep(0.3)  # anything denied would have arrived by now
        assert topic_key(RUN, "planner", "wheel_cmd") in heard
        assert not any(k.endswith(("world/event", "estimator/estimate")) for k in heard), heard
        assert heard.count(topic_key(RUN, "world", "robot_state")) == 1  # the router's own, not the forgery
        # an input it declared (its own forged put is also delivered inside its own session, never beyond it)
        assert topic_key(RUN, "world", "robot_state") in seen and topic_key(RUN, "world", "camera") not in seen
    finally:
        planner.close()
        sub.undeclare()


def test_the_recorder_hears_a_topic_nobody_else_subscribes_to(secured):
    """The world's truth has no subscriber but the launcher's recorder (capture/<run>/**); a declared publisher
    (as the node runtime's) sends only where the router has told it of a subscriber."""
    router, endpoint, creds = secured
    heard: list[str] = []
    sub = router.declare_subscriber(f"capture/{RUN}/**", lambda s: heard.append(str(s.key_expr)))
    world = _client(endpoint, creds.services["world"])
    try:
        publisher = world.declare_publisher(topic_key(RUN, "world", "truth"))
        time.sleep(0.3)
        publisher.put(b"truth")
        assert _wait_for(heard, 1) == [topic_key(RUN, "world", "truth")]
    finally:
        world.close()
        sub.undeclare()


def test_host_names_and_endpoints():
    assert as_tls("tcp/0.0.0.0:7447") == "tls/0.0.0.0:7447" and as_tls("tls/1.2.3.4:5") == "tls/1.2.3.4:5"
    assert san_hosts(["tls/0.0.0.0:7447", "tcp/10.201.1.1:7448", "tls/[::1]:1"]) == [
        "127.0.0.1", "localhost", "10.201.1.1", "::1"]  # fmt: skip


def test_a_service_may_ask_the_worlds_tick_but_not_anothers_counters(secured):
    """A restarted lockstep service rejoins at the tick the world's stats queryable names (services/runtime); the
    router's own session answers on both keys here, so only the policy tells them apart."""
    router, endpoint, creds = secured
    answer = lambda q: q.reply(q.key_expr, b"counters")  # noqa: E731
    queryables = [router.declare_queryable(stats_key(RUN, name), answer) for name in ("world", "estimator")]
    planner = _client(endpoint, creds.services["planner"])
    try:
        time.sleep(0.3)
        replies = [r.ok.payload.to_bytes() for r in planner.get(stats_key(RUN, "world"), timeout=2.0) if r.ok]
        assert replies == [b"counters"]
        assert not [r for r in planner.get(stats_key(RUN, "estimator"), timeout=1.0) if r.ok]
    finally:
        planner.close()
        for q in queryables:
            q.undeclare()
