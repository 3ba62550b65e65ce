"""Re-planning a survey while it runs: F held while the plan is computed, the new plan taking
over where F was, for the right team, and the whole field still covered."""

from __future__ import annotations

import time
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely

from gcs_swarm.mission.domain import SurveyTask
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.survey.planner import covered_by, plan_survey, replan_remaining
from gcs_swarm.survey.replanner import InlineExecutor, SurveyReplanner, worker_process

MISSION = Path(__file__).parents[2] / "missions/examples/rectangular-plot.yaml"


class ManualExecutor(Executor):
    """Holds each submitted call until the test runs it (``finish``)."""

    def __init__(self) -> None:
        self.calls: list[tuple[Future[Any], Any, tuple[Any, ...]]] = []

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        self.calls.append((fut, fn, args))
        return fut

    def finish(self, exc: BaseException | None = None) -> None:
        fut, fn, args = self.calls.pop(0)
        if exc is None:
            fut.set_result(fn(*args))
        else:
            fut.set_exception(exc)


@pytest.fixture(scope="module")
def plan():
    task = load_mission(MISSION).task
    assert isinstance(task, SurveyTask)
    return plan_survey(task, 3)


def centre(replanner: SurveyReplanner, t_s: float) -> np.ndarray:
    return replanner.motion.region_at(t_s).vertices_m.mean(axis=0)


def test_same_team_never_replans(plan) -> None:
    executor = ManualExecutor()
    replanner = SurveyReplanner(plan, executor)
    for t in np.arange(0.0, 30.0, 0.5):
        assert replanner.update(float(t), 3) is None
    assert not executor.calls and not replanner.replans
    assert centre(replanner, 12.0) == pytest.approx(plan.motion.region_at(12.0).vertices_m
                                                    .mean(axis=0))


def test_loss_holds_f_until_the_plan_is_ready_then_continues_from_there(plan) -> None:
    executor = ManualExecutor()
    replanner = SurveyReplanner(plan, executor)
    replanner.update(40.0, 3)
    assert replanner.update(40.05, 2) is None and replanner.replanning
    held = centre(replanner, 40.05)
    for t in (40.1, 41.0, 42.9):  # the worker is busy: F stays where it was
        assert replanner.update(t, 2) is None
        assert centre(replanner, t) == pytest.approx(held)
        assert replanner.motion.velocity_of(t, [held]) == pytest.approx(np.zeros((1, 3)))
    executor.finish()
    new = replanner.update(43.0, 2)
    assert new is not None and new.n_vehicles == 2 and not replanner.replanning
    assert new.swath_width_m == pytest.approx(plan.swath_width_m * 2 / 3)
    # the new plan runs on a clock shifted by the 2.95 s hold: it starts where F was held
    rec = replanner.replans[-1]
    assert (rec.requested_s, rec.ready_s, rec.progress_s) == pytest.approx((40.05, 43.0, 40.05))
    for dt in (0.0, 5.0, 30.0):
        assert centre(replanner, 43.0 + dt) == pytest.approx(
            new.motion.region_at(40.05 + dt).vertices_m.mean(axis=0))
    assert replanner.motion.end_s == pytest.approx(new.motion.end_s + 2.95)
    # old plan up to the loss + new plan = the whole target
    swept = covered_by(plan, 40.05).union(covered_by(new, new.motion.end_s + 1.0))
    # (within the planner's 1 % for a slanted heading, as in test_planner)
    assert plan.target.difference(swept).area < 0.01 * plan.target.area


def test_inline_executor_replans_in_the_same_tick_with_no_hold(plan) -> None:
    replanner = SurveyReplanner(plan, InlineExecutor())
    new = replanner.update(30.0, 2)
    assert new is not None and not replanner.replanning
    expected = replan_remaining(plan, 30.0, 2)
    assert centre(replanner, 50.0) == pytest.approx(
        expected.motion.region_at(50.0).vertices_m.mean(axis=0))
    # a vehicle back: wider again, from where the 2-vehicle plan is
    wider = replanner.update(60.0, 3)
    assert wider is not None and wider.n_vehicles == 3
    assert replanner.replans[-1].progress_s == pytest.approx(60.0)


def test_a_team_change_during_a_replan_is_planned_next(plan) -> None:
    executor = ManualExecutor()
    replanner = SurveyReplanner(plan, executor)
    replanner.update(20.0, 2)
    replanner.update(21.0, 1)  # another loss while the first re-plan runs: nothing new yet
    assert len(executor.calls) == 1
    executor.finish()
    landed = replanner.update(22.0, 1)  # the 2-vehicle plan lands, a 1-vehicle one starts
    assert landed is not None and landed.n_vehicles == 2
    assert replanner.replanning and len(executor.calls) == 1
    executor.finish()
    last = replanner.update(23.0, 1)
    assert last is not None and last.n_vehicles == 1
    swept = (covered_by(plan, 20.0).union(covered_by(replanner.replans[0].plan, 20.0))
             .union(covered_by(last, last.motion.end_s + 1.0)))
    # (within the planner's 1 % for a slanted heading, as in test_planner)
    assert plan.target.difference(swept).area < 0.01 * plan.target.area


def test_a_failed_replan_resumes_the_old_plan_and_is_not_retried(plan) -> None:
    executor = ManualExecutor()
    replanner = SurveyReplanner(plan, executor)
    replanner.update(20.0, 2)
    held = centre(replanner, 20.0)
    executor.finish(RuntimeError("worker died"))
    assert replanner.update(24.0, 2) is None
    assert "worker died" in replanner.errors[0]
    assert not executor.calls  # not retried for the same team
    # the 3-vehicle plan goes on from where F was held
    assert centre(replanner, 24.0) == pytest.approx(held)
    assert centre(replanner, 34.0) == pytest.approx(
        plan.motion.region_at(30.0).vertices_m.mean(axis=0))


def test_worker_process_gives_the_same_plan_as_inline(plan) -> None:
    pool = worker_process()
    replanner = SurveyReplanner(plan, pool)
    try:
        replanner.update(50.0, 2)
        deadline = time.monotonic() + 60.0
        t = 50.0
        while replanner.replanning and time.monotonic() < deadline:
            t += 0.05
            replanner.update(t, 2)
            time.sleep(0.01)  # a control tick's pause between polls, not a wait for behaviour
        assert replanner.replans, "the worker never answered"
    finally:
        replanner.close()
    got = replanner.replans[-1].plan
    want = replan_remaining(plan, 50.0, 2)
    assert got.path_m == pytest.approx(want.path_m)
    assert shapely.equals_exact(got.target, want.target, tolerance=1e-9)


def test_worker_process_ignores_the_terminals_ctrl_c(capfd, tmp_path) -> None:
    """A terminal sends SIGINT (and SIGHUP) to the whole foreground process group: a re-plan
    running in the worker must neither fail of it nor print a KeyboardInterrupt traceback
    into the live view; the coordinator shuts the worker down itself."""
    import os
    import signal

    started = tmp_path / "started"
    pool = worker_process()
    try:
        pid = pool.submit(os.getpid).result(timeout=60)
        # a stand-in for a long re-plan (exec: a builtin, so the spawned worker can unpickle it)
        job = pool.submit(exec, "import pathlib, time\n"
                          f"pathlib.Path({str(started)!r}).touch()\ntime.sleep(1.0)")
        deadline = time.monotonic() + 60
        while not started.exists():
            assert time.monotonic() < deadline, "the job never started"
            time.sleep(0.01)
        for sig in (signal.SIGINT, signal.SIGHUP):
            os.kill(pid, sig)
        assert job.result(timeout=60) is None  # finished normally, not KeyboardInterrupt
        assert pool.submit(os.getpid).result(timeout=60) == pid  # the same worker, alive
    finally:
        pool.shutdown(wait=True)
    err = capfd.readouterr().err
    assert "KeyboardInterrupt" not in err and "Traceback" not in err
