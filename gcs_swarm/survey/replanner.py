"""Keep a survey's F(t) matched to the team flying it (section 6.2).

When the number of vehicles in the partition changes (one lost, or one back), what is still
uncovered is re-planned for the new team (`replan_remaining`: a narrower or wider F from where F
is). Re-planning an irregular field takes about a second, far longer than a control tick, so it
runs on an `Executor`: F is held still where it is (zero velocity; the vehicles hover in their
cells) until the new plan is ready, and the new plan then runs on a clock shifted by the hold, so
it starts exactly where F was held. With an executor that runs at once (`InlineExecutor`, what
the kinematic simulation uses) the new plan takes over in the same tick, with no hold.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from gcs_swarm.coverage.staged import StagedMotion
from gcs_swarm.processes import worker_initializer

from .planner import SurveyPlan, replan_remaining


class InlineExecutor(Executor):
    """Runs each submitted call at once, in the caller's thread."""

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            fut.set_exception(exc)
        return fut


def _warm_up() -> None:
    """Import the planner in a worker process before the first re-plan needs it."""
    from gcs_swarm.survey import planner  # noqa: F401


def worker_process() -> ProcessPoolExecutor:
    """One spawned worker process (no fork of a process running asyncio and sockets), already
    importing the planner so that the first re-plan costs only its computation. It ignores the
    terminal's Ctrl-C and hang-up (`worker_initializer`): the coordinator handles those and
    shuts it down."""
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_initializer)
    pool.submit(_warm_up)
    return pool


@dataclass(frozen=True)
class Replan:
    """One re-plan: asked for at task time ``requested_s`` for ``n_vehicles`` at plan progress
    ``progress_s``; its plan took over at ``ready_s`` (F held in between)."""

    requested_s: float
    ready_s: float
    n_vehicles: int
    progress_s: float
    plan: SurveyPlan


class SurveyReplanner:
    """Owns a survey's staged F(t) (``motion``) and re-plans it when the team size changes.

    Call ``update(t_s, n_members)`` once per control tick with the task time and the number of
    vehicles in the partition, before evaluating ``motion`` at ``t_s``.
    """

    def __init__(self, plan: SurveyPlan, executor: Executor | None = None) -> None:
        self.plan = plan
        self.motion = StagedMotion(plan.motion)
        self.replans: list[Replan] = []
        self._executor: Executor = executor if executor is not None else InlineExecutor()
        self._offset_s = 0.0  # task time minus the current plan's clock (time F was held)
        self._pending: tuple[Future[SurveyPlan], float, float, int] | None = None
        self._failed_n: int | None = None  # a team size whose re-plan failed: not retried
        #: why the last re-plan failed (F then resumes the plan it had), for the operator
        self.errors: list[str] = []

    @property
    def replanning(self) -> bool:
        """A re-plan is being computed (F is held)."""
        return self._pending is not None

    @property
    def pending_future(self) -> Future[SurveyPlan] | None:
        """The re-plan being computed, if any (a lockstep run waits for it)."""
        return None if self._pending is None else self._pending[0]

    def update(self, t_s: float, n_members: int) -> SurveyPlan | None:
        """Start or finish a re-plan; returns the plan that took over in this call, if any."""
        if self._pending is not None:
            taken = self._collect(t_s)
            if taken is None:
                return None
        else:
            taken = None
        if n_members >= 1 and n_members not in (self.plan.n_vehicles, self._failed_n):
            progress_s = t_s - self._offset_s
            fut = self._executor.submit(replan_remaining, self.plan, progress_s, n_members)
            self._pending = (fut, t_s, progress_s, n_members)
            if not fut.done():
                self.motion.hold(t_s)
                return taken
            taken = self._collect(t_s)
        return taken

    def _collect(self, t_s: float) -> SurveyPlan | None:
        assert self._pending is not None
        fut, requested_s, progress_s, n = self._pending
        if not fut.done():
            return None
        self._pending = None
        self._offset_s += t_s - requested_s
        try:
            plan = fut.result()
        except Exception as exc:  # a dead worker or a planner bug must not stop the flight
            self._failed_n = n
            self.errors.append(f"re-plan for {n} vehicles failed ({exc!r}); "
                               "continuing the previous plan")
            self.motion.append(t_s, self.plan.motion, self._offset_s)
            return None
        self._failed_n = None
        self.motion.append(t_s, plan.motion, self._offset_s)
        self.plan = plan
        self.replans.append(Replan(requested_s, t_s, n, progress_s, plan))
        return plan

    def close(self) -> None:
        """Stop the executor (a pending re-plan is abandoned)."""
        self._executor.shutdown(wait=False, cancel_futures=True)
