"""ReplayHistory: in-order insertion with replay, window, base state."""

from services.estimator.history import ReplayHistory


def collect(state, event):
    """A transparent 'filter': the state is the tuple of events applied, in the order applied."""
    return (*state, event), len(state)


def test_late_events_are_inserted_in_order_and_later_ones_replayed():
    h = ReplayHistory((), window_s=10.0, apply=collect)
    for t in (1.0, 2.0, 4.0):
        h.add(t, t)
    outcome, replayed = h.add(3.0, 3.0)
    assert h.latest == (1.0, 2.0, 3.0, 4.0)
    assert outcome == 2 and replayed == 1  # applied after two events; one (t=4) replayed
    _, replayed = h.add(0.5, 0.5)
    assert h.latest == (0.5, 1.0, 2.0, 3.0, 4.0) and replayed == 4


def test_equal_stamps_keep_arrival_order():
    h = ReplayHistory((), window_s=10.0, apply=collect)
    for event in ("a", "b"):
        h.add(1.0, event)
    h.add(0.5, "c")
    assert h.latest == ("c", "a", "b")


def test_window_limits_how_far_back_events_go():
    h = ReplayHistory((), window_s=1.0, apply=collect)
    for t in (0.0, 0.5, 1.0, 1.5, 2.0):
        h.add(t, t)
    assert h.newest_stamp == 2.0
    assert h.accepts(1.0) and h.accepts(5.0)
    assert not h.accepts(0.99)
    # inserting at the window's edge replays from the base kept for the dropped events
    h.add(1.2, 1.2)
    assert h.latest == (0.0, 0.5, 1.0, 1.2, 1.5, 2.0)
