"""`gcs-swarm fly`: the asyncio adapter around the sans-IO `CoordinatorSession`.

One TaskGroup owns the control loop, the GCS heartbeat and the terminal view; links deliver
frames from their event-loop callbacks. Without connection URLs (``--connect`` or the
mission's ``connections:``) the built-in simulator (`sim-bridge`, a child process) flies the
mission's vehicles from their start positions, on the mission origin (or PX4's default one),
at ``--speed K``, and is stopped whatever happens. Time is a `MissionClock` (monotonic wall
time x K), so under the simulator's speed-up the coordinator runs on the same scaled time.
SIGINT, SIGTERM and SIGHUP stop a run safely (`gcs_swarm.stopping`, in `run_fly`).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import gc
import logging
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs_swarm.app import prepare_kernels
from gcs_swarm.coordinator.outcome import describe, vehicle_outcomes
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import GCS_COMPONENT_ID, GCS_SYSTEM_ID, CoordinatorSession
from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED, MissionError
from gcs_swarm.mavlink import Frame, Link, LinkError, Packer, SigningKey, TlogWriter, make_link
from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.domain import Mission
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.run_log import RunLog
from gcs_swarm.stopping import POLL_S as STOP_POLL_S
from gcs_swarm.stopping import StopReport, StopSignals, begin_stop, stop_wait_s, supervise
from gcs_swarm.vehicles.proxy import CONSUMED_MESSAGE_IDS, HEARTBEAT
from gcs_swarm.vehicles.simulator import (
    PX4_DEFAULT_ORIGIN,
    BuiltinSimulator,
    SimPorts,
    SimSpec,
    SimulatorError,
)

COMMAND_ACK, PARAM_VALUE, LOCAL_POSITION_NED = 77, 22, 32
WANTED_IDS = CONSUMED_MESSAGE_IDS | {COMMAND_ACK, PARAM_VALUE}
#: telemetry streams requested from each vehicle (message id -> rate Hz; 0 = switch off a
#: stream PX4 sends by default that the coordinator never reads: parsing is most of its cost;
#: the velocity and position forms need no attitude)
STREAM_RATES_HZ = {32: 30.0, 1: 2.0, 245: 2.0, 242: 0.5, 49: 0.5, 147: 1.0,
                   30: 0.0, 31: 0.0, 33: 0.0, 74: 0.0, 141: 0.0, 85: 0.0, 24: 0.0, 83: 0.0,
                   230: 0.0, 2: 0.0}
#: the attitude form closes the loop on position, velocity and attitude at its own >= 50 Hz
ATTITUDE_STREAM_RATES_HZ = {**STREAM_RATES_HZ, 32: 50.0, 31: 50.0}


def stream_rates_hz(form: str) -> dict[int, float]:
    """Message id -> requested rate (Hz; 0 = off) for a setpoint form."""
    return ATTITUDE_STREAM_RATES_HZ if form == "attitude" else STREAM_RATES_HZ
#: asked for once at connection (MAV_CMD_REQUEST_MESSAGE): the vehicle's origin and home,
#: so positions are known without waiting for the slow streams
REQUEST_ONCE_IDS = (49, 242)
MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE = 511, 512
NAN = float("nan")
VIEW_PERIOD_S = 0.25  # wall seconds between terminal view refreshes
fly_log = logging.getLogger("gcs_swarm.fly")


@dataclass
class MissionClock:
    """Mission seconds = monotonic wall seconds since start x ``speed`` (the simulator's K)."""

    speed: float = 1.0
    _t0: float = 0.0

    def start(self) -> None:
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speed

    def wall_s(self, mission_s: float) -> float:
        """Wall seconds a span of mission seconds takes."""
        return mission_s / self.speed


class SimClock(MissionClock):
    """A `MissionClock` that follows the simulator's own time (its vehicles' time_boot_ms,
    each vehicle's boot offset fixed at its first message): between messages it runs on at
    K x wall time, but never more than ``max_lead_s`` ahead of the simulator and never
    backwards, so a simulator that cannot keep up with ``--speed K`` slows the coordinator
    down with it."""

    def __init__(self, speed: float = 1.0, max_lead_s: float = 0.2) -> None:
        super().__init__(speed)
        self.max_lead_s = max_lead_s
        self._sim_s: float | None = None
        self._sim_wall: float = 0.0
        self._last_s = 0.0
        self._offset_s: dict[int, float] = {}

    def observe(self, sys_id: int, time_boot_ms: int) -> None:
        """A simulator timestamp (ms since that vehicle's boot) just received."""
        boot_s = time_boot_ms / 1000.0
        offset = self._offset_s.get(sys_id)
        if offset is None:
            offset = self._offset_s[sys_id] = self.now_s() - boot_s
        t = boot_s + offset
        if self._sim_s is None or t > self._sim_s:
            self._sim_s, self._sim_wall = t, time.monotonic()

    def now_s(self) -> float:
        if self._sim_s is None:
            est = super().now_s()
        else:
            ahead = (time.monotonic() - self._sim_wall) * self.speed
            est = self._sim_s + min(ahead, self.max_lead_s)
        self._last_s = max(self._last_s, est)
        return self._last_s


class FlyApp:
    """Links, clock, tlog and the session of one `fly` run."""

    def __init__(self, session: CoordinatorSession, urls: list[str], clock: MissionClock,
                 tlog: TlogWriter | None, signing_key: SigningKey | None) -> None:
        self.session = session
        self.clock = clock
        self.tlog = tlog
        self.links: list[Link] = [
            make_link(url, self._frame_handler(i), wanted_ids=WANTED_IDS,
                      signing_key=signing_key, tlog=tlog)
            for i, url in enumerate(urls)
        ]
        self.packer = Packer(GCS_SYSTEM_ID, GCS_COMPONENT_ID, signing_key=signing_key)
        self.route: dict[int, Link] = {}
        self._streams_requested: set[int] = set()
        self._opened = False

    def _frame_handler(self, index: int) -> Callable[[Frame], None]:
        def on_frame(frame: Frame) -> None:
            if frame.msg is None:
                return
            link = self.links[index]
            source: Hashable = (index, getattr(link, "peers", {}).get(frame.sys_id))
            if frame.msg_id == HEARTBEAT and frame.comp_id == 1:
                self.route.setdefault(frame.sys_id, link)
            elif (frame.msg_id == LOCAL_POSITION_NED and isinstance(self.clock, SimClock)
                  and frame.sys_id in self.session.fleet.vehicles):
                # only the mission's vehicles drive the clock (never a stranger on the link)
                self.clock.observe(frame.sys_id, frame.msg.time_boot_ms)
            self.session.handle(frame.msg, self.clock.now_s(), source)
        return on_frame

    def _send(self, sys_id: int, msg: mavlink2.MAVLink_message) -> None:
        link = self.route.get(sys_id)
        if link is not None:
            link.send(self.packer.pack(msg), sys_id)

    def send_all(self, out: list[tuple[int, mavlink2.MAVLink_message]]) -> None:
        """Pack and send a tick's (target system id, message)s, each on the link its
        vehicle's heartbeat came in on (unrouted ones are dropped, as by ``_send``): one
        `Packer.pack_many` and one `Link.send_many` per link instead of a call chain per
        message."""
        route = self.route
        routed = [(link, sid, msg) for sid, msg in out if (link := route.get(sid)) is not None]
        if not routed:
            return
        raws = self.packer.pack_many([msg for _, _, msg in routed])
        first = routed[0][0]
        if all(link is first for link, _, _ in routed):
            first.send_many(raws, [sid for _, sid, _ in routed])
            return
        for (link, sid, _), raw in zip(routed, raws, strict=True):
            link.send(raw, sid)

    def _request_streams(self, now_s: float) -> None:
        """SET_MESSAGE_INTERVAL for the streams the coordinator uses, once per vehicle.

        Sent without ACK tracking: COMMAND_ACK carries only the command id, so several
        outstanding 511s could not be told apart by the command sender.
        """
        for sid, v in self.session.fleet.vehicles.items():
            if sid in self._streams_requested or not v.connected:
                continue
            self._streams_requested.add(sid)
            for msg_id in REQUEST_ONCE_IDS:
                self._send(sid, mavlink2.MAVLink_command_long_message(
                    sid, 1, MAV_CMD_REQUEST_MESSAGE, 0, float(msg_id), 0.0, 0.0, 0.0, 0.0,
                    0.0, 0.0))
            for msg_id, rate in stream_rates_hz(self.session.loop.form).items():
                interval_us = 1e6 / rate if rate > 0 else -1.0  # -1: stream off
                self._send(sid, mavlink2.MAVLink_command_long_message(
                    sid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id), interval_us,
                    NAN, NAN, NAN, NAN, 0.0))

    async def open(self) -> None:
        """Open (bind/connect) every link; LinkError says which URL failed."""
        for link in self.links:
            await link.open()
        self._opened = True

    async def close(self) -> None:
        for link in self.links:
            await link.close()

    async def run(self, stop: asyncio.Event,
                  view: Callable[[], None] | None = None) -> int:
        """Fly until the session is finished; ``view`` is called every VIEW_PERIOD_S."""
        if not self._opened:
            await self.open()
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self._heartbeat())
                tg.create_task(self._control(stop))
                if view is not None:
                    tg.create_task(self._view(view))
        finally:
            await self.close()
        code = self.session.phases.exit_code
        return EXIT_NOT_COMPLETED if code is None else code

    async def _heartbeat(self) -> None:
        hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)  # GCS, AUTOPILOT_INVALID
        while not self.session.finished:
            raw = self.packer.pack(hb)
            for link in self.links:
                link.send(raw)
            await asyncio.sleep(self.clock.wall_s(1.0))

    async def _view(self, view: Callable[[], None]) -> None:
        while not self.session.finished:
            view()
            await asyncio.sleep(VIEW_PERIOD_S)
        view()

    async def _control(self, stop: asyncio.Event) -> None:
        """Tick at the session's rate: on the monotonic wall clock at rate x K, and sooner
        when the mission clock has advanced a whole period since the last tick. The mission
        clock follows the simulator, which may lag (then the wall pace still gives at least
        ``rate`` ticks per mission second) or catch up in a burst (then the mission pace keeps
        setpoints going at ``rate`` of simulated time, or PX4 would see an offboard loss).
        Overruns skip missed ticks, never burst them."""
        dt_s = 1.0 / self.session.tick_rate_hz  # mission seconds
        period_s = dt_s / self.clock.speed  # wall seconds
        next_wall = time.monotonic()
        while not self.session.finished:
            now = self.clock.now_s()
            if stop.is_set():
                self.session.stop(now, "operator stop")
            self._request_streams(now)
            self.send_all(self.session.tick(now))
            next_wall += period_s
            wall = time.monotonic()
            if next_wall < wall - period_s:  # overloaded: skip missed ticks
                next_wall = wall
            delay = min(next_wall - wall, self.clock.wall_s(now + dt_s - self.clock.now_s()))
            await asyncio.sleep(max(delay, 0.0))


def write_fly_outputs(out: Path, session: CoordinatorSession, *,
                      extra: dict[str, Any] | None = None, plots: bool = True) -> dict[str, Any]:
    """summary.json, trajectory.csv (telemetry, mission frame, task time) and the plots of
    `simulate`, through the shared output code; returns the summary."""
    from gcs_swarm.coordinator.record import final_centroids, session_track
    from gcs_swarm.output.files import write_summary, write_trajectory
    from gcs_swarm.output.metrics import Track

    mission, ph = session.mission, session.phases
    completed = ph.completed and ph.exit_code == 0
    sep = session.stats.min_separation_m
    more: dict[str, Any] = {
        "exit_code": EXIT_NOT_COMPLETED if ph.exit_code is None else ph.exit_code,
        "setpoint_form": session.loop.form,
        "min_separation_flight_m": sep if np.isfinite(sep) else None,
        "vehicles_dropped": ph.lost_ids,
        "events": [f"{e.t_s:.2f} {e.phase.value} {e.level}: {e.text}" for e in ph.events],
        **(extra or {}),
    }
    replanner = session.loop.replanner
    if replanner is not None:  # a survey: what it flew for the team it had
        more["survey_replans"] = [
            {"requested_task_s": round(r.requested_s, 3), "ready_task_s": round(r.ready_s, 3),
             "vehicles": r.n_vehicles, "lanes": len(r.plan.lanes),
             "path_length_m": round(r.plan.path_length_m, 2)}
            for r in replanner.replans]
    out.mkdir(parents=True, exist_ok=True)
    track = session_track(session)
    if track is None:  # the task never ran: the contract's fields, nothing to plot
        n = mission.vehicles.count
        summary = {"mission": mission.name, "vehicles": n, "completed": False,
                   "duration_s": 0.0, "coverage_fraction": 0.0, "min_separation_m": None,
                   "max_speed_mps": None, "vehicles_lost": list(range(1, n + 1)),
                   "final_cvt_error_m": None, **more}
        write_summary(out, summary)
        write_trajectory(out, Track(np.zeros(0), np.zeros((0, n, 3)), np.zeros((0, n, 3)),
                                    np.zeros((0, n), dtype=bool)))
        return summary
    from gcs_swarm.output.report import summarise, write_outputs  # matplotlib: load on use

    motion = session.loop.motion
    summary = summarise(mission, motion, track, final_centroids(session),
                        completed=completed, extra=more)
    if plots:
        write_outputs(out, mission, motion, track, summary, tlog_path=out / "flight.tlog")
    else:
        write_summary(out, summary)
        write_trajectory(out, track)
    return summary


@dataclass(frozen=True)
class FlyPlan:
    """Everything `run_fly` decided before flying."""

    mission: Mission
    urls: list[str]
    simulator: SimSpec | None
    signing_key: SigningKey | None
    speed: float
    out: Path


def plan_fly(args: argparse.Namespace, mission: Mission) -> FlyPlan:
    """Resolve URLs, the built-in simulator, key and speed; ValueError for bad values.

    Optional attributes used by tests and scripts (no CLI flags): ``sim_ports``
    (api_port_base, remote_port_base) of the built-in simulator.
    """
    key = SigningKey.from_hex(args.signing_key) if getattr(args, "signing_key", None) else None
    speed = float(getattr(args, "speed", 1.0) or 1.0)
    if not (speed > 0 and np.isfinite(speed)):
        raise ValueError(f"--speed must be a positive number, got {speed}")
    out = Path(getattr(args, "out", None) or ".")
    urls = list(getattr(args, "connect", None) or mission.connections)
    sim = None
    if not urls:
        origin = mission.origin or PX4_DEFAULT_ORIGIN
        mission = dataclasses.replace(mission, origin=origin)
        ports = SimPorts(*getattr(args, "sim_ports", None) or (14580, 14540))
        sim = SimSpec(np.asarray(mission.vehicles.initial_positions_m, dtype=float), origin,
                      speed=speed, ports=ports, seed=mission.seed,
                      signing_key_hex=getattr(args, "signing_key", None))
        urls = ports.listen_urls(mission.vehicles.count)
    return FlyPlan(mission, urls, sim, key, speed, out)


def run_fly(args: argparse.Namespace) -> int:
    """`gcs-swarm fly MISSION [--out DIR] [--connect URL ...] [--speed K] [--signing-key HEX]
    [--quiet]`; returns DESIGN.md's exit code.

    SIGINT (Ctrl-C), SIGTERM and SIGHUP stop the run safely (`gcs_swarm.stopping`): the end
    action on every airborne vehicle, a wait for it bounded in wall time (a second signal
    skips it), every output written, the built-in simulator stopped last, exit status 1 and
    a sentence saying what happened. ``fly.log`` in the output directory logs the run.

    Optional attributes (tests, scripts): ``sim_ports`` (see `plan_fly`),
    ``connect_timeout_s`` (mission seconds to wait for the vehicles, default 30),
    ``stop_timeout_s`` (wall seconds to wait for the end action after a stop signal, default
    `stop_wait_s`).
    """
    from rich.console import Console
    from rich.markup import escape

    from gcs_swarm.coordinator.view import FlyView

    err = Console(stderr=True, highlight=False, soft_wrap=True)

    def fail(text: str, code: int) -> int:
        err.print(f"[red]error:[/red] {escape(text)}")
        return code

    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        return fail(str(exc), EXIT_BAD_INPUT)
    quiet = bool(getattr(args, "quiet", False))
    prepare_kernels(Console(quiet=quiet))  # before the control loop, which must never wait
    try:
        plan = plan_fly(args, mission)
        plan.out.mkdir(parents=True, exist_ok=True)
        config = PhaseConfig(connect_timeout_s=float(
            getattr(args, "connect_timeout_s", None) or PhaseConfig.connect_timeout_s))
        stop_timeout_s = float(getattr(args, "stop_timeout_s", None)
                               or stop_wait_s(config.end_timeout_s, plan.speed))
        n = plan.mission.vehicles.count
        session = CoordinatorSession(
            plan.mission, config=config,
            expected_ids=list(range(1, n + 1)) if plan.simulator else None,
            inject_failures=plan.simulator is not None)
        clock = SimClock(plan.speed) if plan.simulator else MissionClock(plan.speed)
        tlog = TlogWriter(plan.out / "flight.tlog")
        app = FlyApp(session, plan.urls, clock, tlog, plan.signing_key)
    except (ValueError, OSError, NotImplementedError, LinkError) as exc:
        return fail(str(exc), EXIT_BAD_INPUT)
    view = FlyView(session, clock.now_s, Console(quiet=quiet), live=not quiet)
    if plan.simulator is not None:
        view.say(f"starting the built-in simulator: {n} vehicles at {plan.speed:g}x, origin "
                 f"({plan.simulator.origin.lat_deg:.6f}, {plan.simulator.origin.lon_deg:.6f}, "
                 f"{plan.simulator.origin.alt_m:g} m)")
    stops = StopSignals()
    wall0 = time.monotonic()
    with RunLog(plan.out / "fly.log") as run_log:
        run_log_info(f"fly {plan.mission.name}: {n} vehicles, speed {plan.speed:g}, links "
                     f"{plan.urls}, outputs in {plan.out}")

        def poll() -> None:  # every supervise poll: the log file follows the run
            ph = session.phases
            run_log.events(ph.events)
            if ph.phase is Phase.RUN:
                run_log.progress(ph.task_time_s(clock.now_s()), f"phase run, "
                                 f"{len(ph.partition_ids())} vehicles in the partition")

        async def start_simulator(sim: BuiltinSimulator) -> bool:
            """Start it; False if a stop signal came first (it is then stopped)."""
            start = asyncio.ensure_future(sim.start())
            while not start.done():
                await asyncio.wait({start}, timeout=STOP_POLL_S)
                if stops.received and not start.done():
                    start.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await start
                    return False
            start.result()  # SimulatorError: it could not start
            run_log_info(f"built-in simulator running: pid {sim.pid} (its own session), "
                         f"log {sim.log_path}")
            return True

        async def main() -> tuple[int, StopReport | None]:
            stop = asyncio.Event()  # the app's own stop input (unused: `supervise` stops)
            # everything loaded so far (numpy, scipy, pymavlink, the mission) lives for the
            # whole run: out of the collector's reach, a full collection cannot pause the
            # control loop for tens of ms (at --speed 5, 0.2 s of wall time is PX4's 1 s
            # offboard timeout)
            gc.collect()
            gc.freeze()
            clock.start()  # before any frame can arrive (frames are stamped with the clock)
            await app.open()  # bind before the vehicles start talking
            sim = BuiltinSimulator(plan.simulator, plan.out) if plan.simulator else None
            sim_exit: asyncio.Future[int] | None = None
            try:
                if sim is not None:
                    try:
                        started = await start_simulator(sim)
                    except BaseException:
                        await app.close()
                        raise
                    if not started:
                        await app.close()
                        return EXIT_NOT_COMPLETED, begin_stop(
                            session, clock.now_s(), stops.received[0], stop_timeout_s)
                    sim_exit = asyncio.ensure_future(sim.wait_exit())
                with view:
                    run = asyncio.ensure_future(app.run(stop, view.refresh))
                    report = await supervise(run, session, clock.now_s, stops,
                                             timeout_s=stop_timeout_s, sim_exit=sim_exit,
                                             on_poll=poll)
                    code = EXIT_NOT_COMPLETED if run.cancelled() else run.result()
                    return (EXIT_NOT_COMPLETED if report is not None else code), report
            finally:
                if sim is not None:  # last: the vehicles are down (or the wait ran out)
                    status = await sim.stop()
                    run_log_info(f"built-in simulator stopped (pid {sim.pid}, status {status})")
                if sim_exit is not None and not sim_exit.done():
                    sim_exit.cancel()

        report: StopReport | None = None
        error: str | None = None
        stops.install()
        try:
            try:
                code, report = asyncio.run(main())
            except LinkError as exc:
                return fail(str(exc), EXIT_BAD_INPUT)
            except SimulatorError as exc:
                code, error = EXIT_NOT_COMPLETED, str(exc)
            except Exception as exc:  # a bug of the app: still write what the run produced
                fly_log.error("fly stopped by an internal error", exc_info=exc)
                code = EXIT_NOT_COMPLETED
                cause: BaseException = exc
                while isinstance(cause, BaseExceptionGroup) and cause.exceptions:
                    cause = cause.exceptions[0]  # the app's TaskGroup wraps what failed
                left = describe(vehicle_outcomes(session, clock.now_s()))
                error = (f"internal error ({type(cause).__name__}: {cause}): {left}; the "
                         f"traceback is in {plan.out / 'fly.log'}")
            finally:
                tlog.close()
                session.close()
            extra: dict[str, Any] = {"speed": plan.speed, "simulator": plan.simulator is not None,
                                     "wall_time_s": round(time.monotonic() - wall0, 3)}
            if report is not None:
                session.phases.note(report.message, "warning")
                extra["stop"] = report.as_dict()
            elif error is not None:
                session.phases.note(error, "error")
            run_log.events(session.phases.events)  # before the plots, which take seconds
            summary = write_outputs_safely(plan.out, session, extra)
            run_log.events(session.phases.events)
            view.final(summary, plan.out)
            if stops.received and report is None:  # a signal while the outputs were written
                fly_log.warning("signals %s while writing the outputs: ignored",
                                [s.name for s in stops.received])
        finally:
            stops.restore()
        if report is not None:
            err.print(f"[yellow]{escape(report.message)}[/yellow]")
            return EXIT_NOT_COMPLETED
        if code != 0:  # the reason, even with --quiet
            errors = [e.text for e in session.phases.events if e.level == "error"]
            fail(errors[-1] if errors else "mission not completed", code)
            if session.faults:
                err.print(f"details in {plan.out / 'fly.log'}")
        return code


def run_log_info(text: str) -> None:
    """One line in fly.log (`gcs_swarm.output.run_log`)."""
    fly_log.info("%s", text)


def write_outputs_safely(out: Path, session: CoordinatorSession,
                         extra: dict[str, Any]) -> dict[str, Any]:
    """`write_fly_outputs`; if the plots fail, logged, and summary.json and trajectory.csv
    are written without them (the outputs of a run are never lost to a plotting bug)."""
    try:
        return write_fly_outputs(out, session, extra=extra)
    except Exception as exc:
        fly_log.error("writing the plots failed; summary and trajectory only", exc_info=exc)
        return write_fly_outputs(out, session, extra=extra, plots=False)
