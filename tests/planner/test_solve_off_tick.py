"""The planners' solve steps off the tick (services/planner/solve_worker.py): realtime, and lockstep waiting for
them at the next tick."""

import random
import sys
import threading
import time

import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, run_episode
from services.common.geometry import RobotGeometry
from services.planner import make_planner
from services.planner.solve_worker import SolveWorker

from .test_moving import SHAPES, _inputs

GEOMETRY = RobotGeometry()


class SolvedAfterTick:
    """The worker's order without its thread: each tick's solve step runs after the tick's command, so the
    command tracks the plan finished since the tick before (the worst case: a worker one tick behind)."""

    def __init__(self, planner):
        self.inner = planner
        planner.solve_off_tick = True

    def plan(self, *args):
        cmd = self.inner.plan(*args)
        if (job := self.inner.take_solve()) is not None:
            self.inner.commit_solve(job, self.inner.run_solve(job))
        return cmd


@pytest.mark.slow
@pytest.mark.parametrize("planner_name", ["moving", "intercept"])
@pytest.mark.parametrize("name", ["straight 0.125 m/s, robot beside it", "circling object"])
def test_a_plan_one_tick_behind_catches_as_the_plan_in_the_tick_does(name, planner_name):
    sc = SHAPES[name]
    in_tick = run_episode(make_planner(planner_name, PAPER_LIMITS, GEOMETRY), sc, GEOMETRY)
    planner = make_planner(planner_name, PAPER_LIMITS, GEOMETRY)
    off_tick = run_episode(SolvedAfterTick(planner), sc, GEOMETRY)
    assert in_tick.captured and off_tick.captured and off_tick.min_gap > 0.0
    # the first plan a tick later (a cold solve takes 2-3 steps), each renewal tracked a tick old: a few ticks
    assert abs(off_tick.capture_time - in_tick.capture_time) <= 0.2 + 0.03 * in_tick.capture_time
    assert planner.take_solve() is None  # every step asked for was taken


def test_a_solve_prepared_before_the_plan_was_dropped_is_not_committed():
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    planner.solve_off_tick = True
    now, dt, robot, target = _inputs()
    planner.plan(now, dt, robot, target)
    assert planner.solves == 0  # off the tick: the tick only left its inputs
    job = planner.take_solve()
    assert job is not None and planner.take_solve() is None  # each tick's inputs are solved once
    assert job[0] is not None and job[1] is not None  # the IPOPT step and the fallback's search (it drove)
    result = planner.run_solve(job)
    planner._replace()  # the progress rule dropped the plan while the solve ran
    planner.commit_solve(job, result)
    assert planner.plan_ is None and planner._iterate is None and planner.solves == 0
    planner.plan(now, dt, robot, target)
    job = planner.take_solve()
    planner.target_lost()  # and the fallback's search is dropped when the target is lost meanwhile
    planner.commit_solve(job, planner.run_solve(job))
    assert planner.fallback._ref is None and planner.plan_ is None


def test_the_worker_solves_what_the_ticks_leave_and_stops_when_closed():
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    lock = threading.Lock()
    switch_interval = sys.getswitchinterval()
    worker = SolveWorker(planner, lock)
    assert sys.getswitchinterval() < switch_interval  # the tick takes the GIL back from the search quickly
    now, dt, robot, target = _inputs()
    deadline = time.monotonic() + 60.0  # a hang detector, not a speed figure
    while planner.solves == 0 and time.monotonic() < deadline:
        with lock:
            planner.plan(now, dt, robot, target)
        worker.poke()
        time.sleep(0.05)
    worker.close()
    assert planner.solves > 0 and planner.plan_ is not None and worker.errors == 0
    assert not worker._thread.is_alive() and sys.getswitchinterval() == switch_interval


class FailingOnce:
    """A planner whose first solve raises: the worker counts it and goes on."""

    solve_off_tick = False

    def __init__(self):
        self.asked, self.runs, self.committed = 0, 0, threading.Event()

    def take_solve(self):
        return "job"

    def run_solve(self, job):
        self.runs += 1
        if self.runs == 1:
            raise FloatingPointError("the solver's first step went wrong")
        return ("solution", "multipliers")

    def commit_solve(self, job, result):
        self.committed.set()


def test_a_solve_step_that_raises_is_counted_and_the_worker_goes_on(caplog):
    planner = FailingOnce()
    worker = SolveWorker(planner, threading.Lock())
    assert planner.solve_off_tick
    worker.poke()
    deadline = time.monotonic() + 30.0
    while planner.runs < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    worker.poke()
    assert planner.committed.wait(30.0)
    worker.close()
    assert worker.errors == 1 and "solve step failed" in caplog.text


class ThroughTheWorker:
    """The node's order with the real worker in lockstep: the tick waits for the last step, plans, and leaves
    its step to the worker once its command is out (services/planner/node.py)."""

    def __init__(self, planner):
        self.inner, self.lock = planner, threading.Lock()
        self.worker = SolveWorker(planner, self.lock, lockstep=True)

    def plan(self, *args):
        self.worker.wait()
        with self.lock:
            cmd = self.inner.plan(*args)
        self.worker.poke()
        return cmd


@pytest.mark.slow
def test_lockstep_through_the_worker_is_the_plan_one_tick_behind_exactly():
    """Whatever the threads' timing, a lockstep tick drives the plan solved from the tick before: the same
    episode, tick for tick, as the solve run right after each tick's command."""
    sc = SHAPES["circling object"]
    after_tick = run_episode(SolvedAfterTick(make_planner("moving", PAPER_LIMITS, GEOMETRY)), sc, GEOMETRY, record=True)
    driven = ThroughTheWorker(make_planner("moving", PAPER_LIMITS, GEOMETRY))
    try:
        worker_run = run_episode(driven, sc, GEOMETRY, record=True)
    finally:
        driven.worker.close()
    assert worker_run.captured and worker_run.capture_time == after_tick.capture_time
    assert worker_run.robot_path == after_tick.robot_path and driven.worker.errors == 0


class SlowAndCounting:
    """A planner whose steps take a random few milliseconds: counts the steps taken and committed."""

    solve_off_tick = False

    def __init__(self, fail_on: int = -1):
        self.taken = self.committed = 0
        self.fail_on, self.rng = fail_on, random.Random(3)

    def take_solve(self):
        self.taken += 1
        return self.taken

    def run_solve(self, job):
        time.sleep(self.rng.uniform(0.0, 0.01))
        if job == self.fail_on:
            raise FloatingPointError("this step went wrong")
        return job

    def commit_solve(self, job, result):
        self.committed += 1


@pytest.mark.parametrize("fail_on", [-1, 4])
def test_in_lockstep_the_next_tick_waits_for_the_step_the_last_one_left(fail_on):
    planner = SlowAndCounting(fail_on)
    switch_interval = sys.getswitchinterval()
    worker = SolveWorker(planner, threading.Lock(), lockstep=True)
    assert sys.getswitchinterval() == switch_interval  # nothing in a lockstep tick runs beside the step
    try:
        for tick in range(12):
            worker.wait()
            assert planner.taken == tick and planner.committed == tick - (0 <= fail_on <= tick)
            worker.poke()
        worker.wait()
    finally:
        worker.close()
    assert planner.taken == 12 and worker.errors == (1 if fail_on >= 0 else 0)
