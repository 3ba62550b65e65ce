"""Safe stops of a `fly` run: SIGINT (Ctrl-C), SIGTERM and SIGHUP (the terminal closed).

The first signal stops the task: the session runs the mission's end action (land or return)
on every airborne vehicle, and `supervise` waits for it, bounded in WALL seconds (a mission
clock that follows a frozen simulator must never make it hang). A Ctrl-C (SIGINT) after the
first signal skips the wait once the end commands have gone out; a repeated SIGTERM or SIGHUP
does not (a closed terminal sends SIGHUP twice: the kernel's, then the shell's to its jobs).
Whatever ends the wait, the caller then writes every output and exits 1 with
`StopReport.message`.

`StopSignals` only records signals (a Python handler that appends to a list); `supervise`
polls it from the event loop, so there is one path for a signal whatever the phase.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

from gcs_swarm.coordinator.outcome import VehicleOutcome, describe, vehicle_outcomes
from gcs_swarm.coordinator.session import CoordinatorSession

log = logging.getLogger(__name__)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: who sent it, for the operator
SENDER = {signal.SIGINT: "the operator (SIGINT)", signal.SIGTERM: "SIGTERM",
          signal.SIGHUP: "the terminal closing (SIGHUP)"}
POLL_S = 0.1  # wall seconds between two looks at the signals and the simulator
#: wall seconds added to the end action's own timeout (mission s / K): command round trips
STOP_SLACK_S = 5.0
#: after a second Ctrl-C, wall seconds to wait for one more control tick (the one that sends
#: the end commands when both signals came within a tick)
SKIP_TICK_WAIT_S = 1.0


def stop_wait_s(end_timeout_s: float, speed: float) -> float:
    """Default bound on the wait for the end action, wall seconds: its mission-time timeout
    at ``speed`` plus STOP_SLACK_S."""
    return end_timeout_s / speed + STOP_SLACK_S


class StopSignals:
    """Records SIGINT, SIGTERM and SIGHUP between ``install()`` and ``restore()``.

    On SIGHUP, standard output and error that are a terminal are pointed at /dev/null: the
    terminal is gone, and writing to it would fail (EIO) while the outputs are written.
    """

    def __init__(self) -> None:
        self.received: list[signal.Signals] = []
        self._saved: dict[signal.Signals, Any] = {}
        self._tty_fds: list[int] = []

    def install(self) -> StopSignals:
        # which of stdout/stderr are the terminal: once it hangs up, isatty() says no (EIO)
        self._tty_fds = [fd for fd in (1, 2) if os.isatty(fd)]
        for sig in STOP_SIGNALS:
            self._saved[sig] = signal.signal(sig, self._handler)
        return self

    def restore(self) -> None:
        for sig, old in self._saved.items():
            signal.signal(sig, old)
        self._saved.clear()

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        sig = signal.Signals(signum)
        self.received.append(sig)
        if sig is signal.SIGHUP and self._tty_fds:
            _detach_terminal(self._tty_fds)
            self._tty_fds = []


def _detach_terminal(fds: list[int]) -> None:
    """Point ``fds`` (the terminal's) at /dev/null."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            with contextlib.suppress(OSError):
                os.dup2(devnull, fd)
    finally:
        os.close(devnull)


@dataclass
class StopReport:
    """How a stopped run ended: the signals, when (mission and task s, phase), whether the
    wait for the end action was skipped (a later Ctrl-C) or ran out (``timeout_s``, wall),
    the simulator's exit status if it died, and every vehicle's final state."""

    signals: list[str] = field(default_factory=list)
    sender: str = ""
    mission_s: float = 0.0
    task_s: float = 0.0
    phase: str = ""
    skipped: bool = False
    timed_out: bool = False
    timeout_s: float = math.inf
    simulator_exit: int | None = None
    wait_wall_s: float = 0.0
    vehicles: list[VehicleOutcome] = field(default_factory=list)

    @property
    def airborne_ids(self) -> list[int]:
        """Vehicles not known to be down."""
        return [o.sys_id for o in self.vehicles if o.airborne]

    @property
    def message(self) -> str:
        """One sentence for the operator, e.g. "stopped by the operator (SIGINT) at task
        117 s: 3 vehicles landed"."""
        when = (f"at task {self.task_s:.0f} s" if self.phase in ("run", "end")
                else f"in phase {self.phase} (mission time {self.mission_s:.0f} s)")
        if self.simulator_exit is not None and not self.signals:
            return (f"the built-in simulator exited unexpectedly (status "
                    f"{self.simulator_exit}) {when}; its vehicles are gone")
        text = f"stopped by {self.sender} {when}"
        if self.skipped:
            again = "a second SIGINT" if self.signals[0] == "SIGINT" else "a SIGINT (Ctrl-C)"
            text += f"; {again} skipped the wait for the end action"
        elif self.timed_out:
            text += f"; the end action did not finish within {self.timeout_s:.0f} s"
        elif self.simulator_exit is not None:
            text += f"; the built-in simulator exited (status {self.simulator_exit})"
        return f"{text}: {describe(self.vehicles)}"

    def as_dict(self) -> dict[str, Any]:
        """The report for summary.json."""
        return {"message": self.message, "signals": self.signals,
                "mission_time_s": round(self.mission_s, 3), "task_time_s": round(self.task_s, 3),
                "phase": self.phase, "wait_skipped": self.skipped, "wait_timed_out": self.timed_out,
                "wait_wall_s": round(self.wait_wall_s, 3), "simulator_exit": self.simulator_exit,
                "vehicles": {str(o.sys_id): {"state": o.state, "mode": o.mode.value,
                                             "fate": o.fate} for o in self.vehicles},
                "vehicles_airborne": self.airborne_ids}


async def supervise(run: asyncio.Task[int], session: CoordinatorSession,
                    now_s: Callable[[], float], stops: StopSignals, *, timeout_s: float,
                    sim_exit: asyncio.Future[int] | None = None,
                    on_poll: Callable[[], None] | None = None) -> StopReport | None:
    """Wait for ``run`` (the app flying ``session``) to end; stop it safely on a signal or if
    the simulator (``sim_exit``: its exit status) dies. Returns None when nothing stopped the
    run, else what happened; ``run`` is done (or cancelled) on return. ``on_poll`` is called
    every POLL_S."""
    report: StopReport | None = None
    handled = 0
    deadline = math.inf
    stop_wall = 0.0
    skip_from_tick: int | None = None  # leave once the tick counter passes this
    skip_deadline = math.inf
    while not run.done():
        waiters: set[asyncio.Future[Any]] = {run}
        if sim_exit is not None and not sim_exit.done():
            waiters.add(sim_exit)
        wall = time.monotonic()
        await asyncio.wait(waiters, timeout=max(0.0, min(POLL_S, deadline - wall)),
                           return_when=asyncio.FIRST_COMPLETED)
        if on_poll is not None:
            on_poll()
        wall = time.monotonic()
        if len(stops.received) > handled:
            names = [s.name for s in stops.received]
            if report is None:
                report = begin_stop(session, now_s(), stops.received[0], timeout_s)
                stop_wall, deadline = wall, wall + timeout_s
            report.signals = names
            later = stops.received[max(handled, 1):]
            if signal.SIGINT in later and skip_from_tick is None:
                report.skipped = True
                skip_from_tick = session.stats.ticks
                skip_deadline = wall + SKIP_TICK_WAIT_S
                log.warning("SIGINT again: not waiting for the end action")
            elif later:
                log.warning("%s again: still waiting for the end action (Ctrl-C not to wait)",
                            "/".join(s.name for s in later))
            handled = len(names)
        if sim_exit is not None and sim_exit.done() and skip_from_tick is None and not run.done():
            code = sim_exit.result()
            if report is None:
                report = begin_stop(session, now_s(), None, timeout_s)
                stop_wall = wall
            report.simulator_exit = code
            log.error("the built-in simulator exited with status %s", code)
            skip_from_tick, skip_deadline = session.stats.ticks, wall  # nothing to wait for
        if skip_from_tick is not None and (session.stats.ticks > skip_from_tick
                                           or wall >= skip_deadline):
            break
        if wall >= deadline:
            assert report is not None  # the deadline is set with the report
            report.timed_out = True
            log.warning("the end action did not finish within %.1f s (wall)", timeout_s)
            break
    if not run.done():
        run.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await run
    if report is not None:
        report.wait_wall_s = time.monotonic() - stop_wall
        report.vehicles = vehicle_outcomes(session, now_s())
        log.warning("%s", report.message)
    return report


def begin_stop(session: CoordinatorSession, now_s: float, sig: signal.Signals | None,
           timeout_s: float) -> StopReport:
    """Record when the stop came (``sig``; None: the simulator died) and start the end
    action (`CoordinatorSession.stop`)."""
    ph = session.phases
    report = StopReport(sender=SENDER.get(sig, "") if sig is not None else "",
                        mission_s=now_s, task_s=ph.task_time_s(now_s), phase=ph.phase.value,
                        timeout_s=timeout_s)
    action = {"land": "landing", "rtl": "returning"}.get(session.mission.end_action,
                                                      session.mission.end_action)
    if sig is None:
        reason = "the built-in simulator exited"
    elif sig is signal.SIGINT:
        reason = f"signal SIGINT (Ctrl-C): {action} every vehicle; Ctrl-C again not to wait"
    else:
        reason = f"signal {sig.name}: {action} every vehicle"
    session.stop(now_s, reason)
    log.warning("stopping at mission time %.2f s (task %.2f s, phase %s): %s", now_s,
                report.task_s, report.phase, reason)
    return report
