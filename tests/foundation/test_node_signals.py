"""A service's stop event survives a signal that arrives while the main thread holds its lock."""

import os
import signal
import threading

import pytest

from services.runtime.node import StopEvent, install_signal_handlers


class _Hung(Exception):
    pass


def _raise_hung(_signum, _frame):
    raise _Hung


@pytest.fixture
def restore_signals():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)}
    yield
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    for s, h in saved.items():
        signal.signal(s, h)


def test_a_sigterm_that_interrupts_the_stop_events_lock_still_stops(restore_signals):
    stop = StopEvent()
    install_signal_handlers(stop)
    signal.signal(signal.SIGALRM, _raise_hung)  # a deadlocked handler fails the test instead of hanging it
    signal.setitimer(signal.ITIMER_REAL, 2.0)
    with stop._cond:  # the lock set() and wait() hold; the signal's handler now runs in this same thread
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(10_000):  # handlers run between bytecodes
            if stop.is_set():
                break
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    assert stop.is_set()


def test_the_stop_events_lock_is_reentrant_where_a_plain_events_is_not():
    plain, stop = threading.Event(), StopEvent()
    with plain._cond:
        assert not plain._cond.acquire(blocking=False)  # a handler's nested set() would wait here for ever
    with stop._cond:
        assert stop._cond.acquire(blocking=False)
        stop._cond.release()
    stop.set()
    assert stop.wait(0.0)
