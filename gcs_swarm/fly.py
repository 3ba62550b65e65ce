"""`gcs-swarm fly`: the asyncio adapter around the sans-IO `CoordinatorCore`.

The adapter is sockets and a clock: transports hand every datagram to the core, the control
task runs the core's timer and sends what it returns, the view refreshes on the wall clock;
one TaskGroup owns them. Without connection URLs (``--connect`` or the mission's
``connections:``) the built-in simulator (`sim-bridge`, a child process) flies the mission's
vehicles from their start positions, on the mission origin (or PX4's default one), at
``--speed K`` (``max``: as fast as the CPUs allow), in lockstep with the coordinator
(`gcs_swarm.coordinator.lockstep`): the same seed gives the same flight at any speed and
load. With real autopilots (PX4 SITL, vehicles) or a free-running simulator there is no
lockstep and time is the vehicles' (`gcs_swarm.clocks`).
SIGINT, SIGTERM and SIGHUP stop a run safely (`gcs_swarm.stopping`, in `run_fly`).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import gc
import logging
import math
import queue
import sys
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs_swarm.app import prepare_kernels
from gcs_swarm.clocks import Clock, LockstepClock, MissionClock, VehicleClock
from gcs_swarm.coordinator.core import CoordinatorCore, LinkSpec
from gcs_swarm.coordinator.keys import KeyCommands, KeyReader
from gcs_swarm.coordinator.lockstep import LockstepGate
from gcs_swarm.coordinator.operator import CommandReply, OperatorCommand
from gcs_swarm.coordinator.outcome import describe, vehicle_outcomes
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED, MissionError
from gcs_swarm.mavlink import SigningKey, TlogWriter
from gcs_swarm.mavlink.transport import Transport, TransportError, make_transport
from gcs_swarm.mission.domain import Mission
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.run_log import RunLog
from gcs_swarm.stopping import POLL_S as STOP_POLL_S
from gcs_swarm.stopping import StopReport, StopSignals, begin_stop, stop_wait_s, supervise
from gcs_swarm.web import WebError

if TYPE_CHECKING:
    from gcs_swarm.coordinator.view import FlyView
    from gcs_swarm.web.server import Endpoint, WebServer
from gcs_swarm.vehicles.simulator import (
    PX4_DEFAULT_ORIGIN,
    BuiltinSimulator,
    SimPorts,
    SimSpec,
    SimulatorError,
)

VIEW_PERIOD_S = 0.25  # wall seconds between terminal view refreshes
#: lockstep: wall seconds without the simulator reaching a tick before the grants are sent
#: again (a datagram may be lost), and before the simulator is given up as dead
REGRANT_WALL_S = 0.5
LOCKSTEP_DEAD_WALL_S = 15.0
#: lockstep: wall seconds a survey re-plan may hold the simulator (it is waited for, so the
#: hold lasts the same simulation time whatever the machine's load)
REPLAN_WAIT_WALL_S = 120.0
#: lockstep: largest datagram of joined packets to the simulator, bytes (an Ethernet MTU less
#: the IP and UDP headers: a ``--connect``ed ``sim-bridge --lockstep`` may be on a network)
COALESCE_MAX_BYTES = 1472
#: free-running: when the next tick is at most this many wall seconds away, datagrams wait in
#: the kernel and are read just before it (one wake-up per tick, not one per datagram or two:
#: half the coordinator's CPU at 100 vehicles was waking up). Bounded so that a slow tick rate
#: cannot hold more than the sockets' buffers take (250 vehicles' streams for 50 ms, ~1 MB).
HOLD_READS_WALL_S = 0.05
fly_log = logging.getLogger("gcs_swarm.fly")


class FlyApp:
    """Transports, clock and core of one `fly` run.

    ``lockstep``: the gate of a lockstep simulator (the clock must then be its
    `LockstepClock`); None: free-running, ticks every period of ``clock``.
    """

    def __init__(self, session: CoordinatorSession, urls: list[str], clock: Clock,
                 tlog: TlogWriter | None, signing_key: SigningKey | None, *,
                 lockstep: LockstepGate | None = None) -> None:
        self.session = session
        self.clock = clock
        self.tlog = tlog
        self.transports: list[Transport] = [
            make_transport(url, self._receiver(i)) for i, url in enumerate(urls)]
        specs = [LinkSpec(stream=t.stream,
                          fixed_path=None if t.fixed_peer is None and not t.stream
                          else (i, t.fixed_peer))
                 for i, t in enumerate(self.transports)]
        self.core = CoordinatorCore(
            session, specs, signing_key=signing_key, tlog=tlog, lockstep=lockstep,
            on_vehicle_time=clock.observe if isinstance(clock, VehicleClock) else None)
        self._progress = asyncio.Event()  # lockstep: a simulator status arrived
        self._opened = False
        #: operator commands from another thread (the terminal's keys), carried out before
        #: the next tick; each reply goes to ``on_reply``
        self.commands: queue.SimpleQueue[OperatorCommand] = queue.SimpleQueue()
        self.on_reply: Callable[[CommandReply], None] | None = None
        #: operator commands from this event loop (the web page), each with the future
        #: its reply resolves, carried out with the others before the next tick
        self._requests: list[tuple[OperatorCommand, asyncio.Future[CommandReply]]] = []

    def _receiver(self, index: int) -> Callable[[bytes, Hashable], None]:
        def on_bytes(data: bytes, peer: Hashable) -> None:
            core = self.core
            gate = core.lockstep
            before = gate.statuses if gate is not None else 0
            core.receive_datagram(data, (index, peer), self.clock.now_s())
            if gate is not None and gate.statuses != before:
                self._progress.set()
        return on_bytes

    def link_summary(self) -> dict[str, Any]:
        """What came in over the links, for summary.json: per vehicle the packets received,
        lost (sequence gaps), late; per link its URL, datagrams and the parser's counts;
        with signing, the verifier's counts (accepted, unsigned, bad signature, replayed)."""
        core = self.core
        links = []
        for t, parser in zip(self.transports, core.parsers, strict=True):
            entry: dict[str, Any] = {"url": t.endpoint.url, "tx_packets": t.tx_packets,
                                     "tx_drops": t.tx_drops,
                                     "parser": dataclasses.asdict(parser.stats)}
            rx = getattr(t, "rx_datagrams", None)
            if rx is not None:
                entry["rx_datagrams"] = rx
            links.append(entry)
        summary: dict[str, Any] = {"vehicles": core.link_quality.summary(), "links": links,
                                   "unroutable_packets": core.unroutable}
        if core.signing_counters is not None:  # one verifier for every link
            summary["signing"] = core.signing_counters.as_dict()
        return summary

    def flush(self) -> None:
        """Send everything the core has queued, each packet on its path's transport; to a
        lockstep simulator, each path's packets in as few datagrams as they fit in
        (`coalesce`)."""
        out = self.core.datagrams_to_send(self.clock.now_s())
        if not out:
            return
        if self.core.lockstep is not None and len(out) > 1:
            out = coalesce(out)
        transports = self.transports
        if len(transports) == 1:
            transports[0].send_many((raw, peer) for raw, (_, peer) in out)
            return
        for k, t in enumerate(transports):
            t.send_many((raw, peer) for raw, (i, peer) in out if i == k)

    async def open(self) -> None:
        """Open (bind/connect) every transport; TransportError says which URL failed."""
        for t in self.transports:
            await t.open()
        self._opened = True

    async def close(self) -> None:
        for t in self.transports:
            await t.close()

    async def run(self, view: Callable[[], None] | None = None) -> int:
        """Fly until the session is finished; ``view`` is called every VIEW_PERIOD_S."""
        if not self._opened:
            await self.open()
        try:
            async with asyncio.TaskGroup() as tg:
                control = self._lockstep if self.core.lockstep is not None else self._free
                tg.create_task(control())
                if view is not None:
                    tg.create_task(self._view(view))
        finally:
            await self.close()
        code = self.session.phases.exit_code
        return EXIT_NOT_COMPLETED if code is None else code

    async def _view(self, view: Callable[[], None]) -> None:
        while not self.session.finished:
            view()
            await asyncio.sleep(VIEW_PERIOD_S)
        view()

    def tick(self, now_s: float) -> None:
        """Run the core's timer at ``now_s`` (mission clock) and send what it queued."""
        self._operator_commands(now_s)
        self.core.handle_timer(now_s)
        self.flush()

    def request(self, cmd: OperatorCommand) -> asyncio.Future[CommandReply]:
        """Queue an operator command from this event loop (the web page) for the next tick;
        the future gets its reply. Cancel it to take the command back before that tick."""
        fut: asyncio.Future[CommandReply] = asyncio.get_running_loop().create_future()
        self._requests.append((cmd, fut))
        return fut

    def _operator_commands(self, now_s: float) -> None:
        """Carry out the operator's commands queued since the last tick (their vehicle
        commands leave with this tick's)."""
        while not self.commands.empty():
            reply = self.session.operator_command(now_s, self.commands.get_nowait())
            if self.on_reply is not None:
                self.on_reply(reply)
        if self._requests:
            requests, self._requests = self._requests, []
            for cmd, fut in requests:
                if not fut.done():  # (a cancelled one was taken back)
                    fut.set_result(self.session.operator_command(now_s, cmd))

    async def _free(self) -> None:
        """Free-running: tick whenever the clock reaches the core's timer. Between ticks
        the wait is the wall time the remaining mission time takes, re-read after every wake
        (a clock that follows a lagging simulator stretches it); the core skips missed ticks,
        never bursts them. A tick close ahead holds the datagrams until it (HOLD_READS_WALL_S)
        and reads them all first, so it still sees everything that arrived before it."""
        core, clock = self.core, self.clock
        held = False
        try:
            while not core.finished:
                due = core.next_timer()
                if held:
                    for t in self.transports:
                        t.read_pending()
                now = clock.now_s()
                if due is not None and now >= due:
                    self.tick(now)
                    continue
                wait = clock.wall_s(due - now) if due is not None else REGRANT_WALL_S
                hold = due is not None and wait <= HOLD_READS_WALL_S
                if hold != held:
                    for t in self.transports:
                        t.hold_reads(hold)
                    held = hold
                await asyncio.sleep(min(max(wait, 0.0), REGRANT_WALL_S))
        finally:
            if held:
                for t in self.transports:
                    t.hold_reads(False)

    async def _lockstep(self) -> None:
        """Lockstep: tick as soon as the simulator has stepped to the next tick, then send
        the commands and the next grant. Wall time only bounds the waits: grants are sent
        again after REGRANT_WALL_S without progress, and a simulator silent for
        LOCKSTEP_DEAD_WALL_S ends the run."""
        core, gate = self.core, self.core.lockstep
        assert gate is not None
        last_progress = time.monotonic()
        while not core.finished:
            due = core.next_timer()
            if due is None:
                self.flush()  # a grant for a vehicle heard late
                self._progress.clear()
                try:
                    async with asyncio.timeout(REGRANT_WALL_S):  # no task, unlike wait_for
                        await self._progress.wait()
                    continue
                except TimeoutError:
                    pass
                if time.monotonic() - last_progress > LOCKSTEP_DEAD_WALL_S:
                    waiting = ", ".join(map(str, gate.waiting_for())) or "all"
                    self.session.abort(gate.now_s, "the simulator stopped stepping: no "
                                       f"lockstep status from vehicle(s) {waiting} for "
                                       f"{LOCKSTEP_DEAD_WALL_S:g} s")
                    return
                core.regrant()
                self.flush()
                continue
            await self._finish_pending_work()
            self._operator_commands(due)
            core.handle_timer(due)
            self.flush()
            last_progress = time.monotonic()
            if core.next_timer() is not None:  # due again at once (else the wait yields)
                await asyncio.sleep(0)  # the view, signals and sockets get their turn

    async def _finish_pending_work(self) -> None:
        """Work done off the control tick joins the lockstep: a survey re-plan in its worker
        is waited for (in wall time) before the simulator may step on, so the hold it causes
        lasts the same simulation time at any speed and load."""
        replanner = self.session.loop.replanner
        fut = replanner.pending_future if replanner is not None else None
        if fut is None or fut.done():
            return
        try:
            await asyncio.wait_for(asyncio.wrap_future(fut), REPLAN_WAIT_WALL_S)
        except Exception:  # its error is the re-planner's to report, at its next update
            return


def operator_keys(view: FlyView, app: FlyApp) -> KeyReader | None:
    """The terminal's keys as operator commands (`coordinator.keys`), when the view is live
    on a terminal and stdin is one; None otherwise (pipes, --quiet, tests)."""
    if not view.live or not sys.stdin.isatty():
        return None
    commands = KeyCommands()
    reader = KeyReader(sys.stdin.fileno(), commands)
    view.keys = commands
    app.commands = reader.commands

    def show(reply: CommandReply) -> None:
        commands.prompt = reply.text

    app.on_reply = show
    return reader


def _origin_summary(session: CoordinatorSession) -> dict[str, Any] | None:
    """The mission frame's origin as flown (WGS-84) and where it came from."""
    origin = session.fleet.mission_origin
    if origin is None:
        return None
    return {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_m": origin.alt_m,
            "source": session.phases.origin_source}


def coalesce(packets: list[tuple[bytes, tuple[int, Hashable]]],
             max_bytes: int = COALESCE_MAX_BYTES) -> list[tuple[bytes, tuple[int, Hashable]]]:
    """The packets of each path joined into datagrams of at most ``max_bytes`` (whole packets,
    in order; a longer packet alone). For a lockstep simulator only: sim-bridge parses every
    packet of a datagram in order, and one datagram per vehicle per tick (its setpoint, then
    its grant) wakes it once instead of twice."""
    joined: dict[tuple[int, Hashable], list[bytes]] = {}
    size: dict[tuple[int, Hashable], int] = {}
    out: list[tuple[bytes, tuple[int, Hashable]]] = []
    for raw, path in packets:
        held = joined.get(path)
        if held is None:
            joined[path] = [raw]
            size[path] = len(raw)
            continue
        if size[path] + len(raw) > max_bytes:
            out.append((b"".join(held), path))
            held.clear()
            size[path] = 0
        held.append(raw)
        size[path] += len(raw)
    out.extend((b"".join(held), path) for path, held in joined.items() if held)
    return out


def write_fly_outputs(out: Path, session: CoordinatorSession, *,
                      extra: dict[str, Any] | None = None, plots: bool = True) -> dict[str, Any]:
    """summary.json, trajectory.csv (telemetry, mission frame, task time) and the plots of
    `simulate`, through the shared output code; returns the summary."""
    from gcs_swarm.coordinator.record import final_centroids, flown_ids, session_track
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
        "mission_origin": _origin_summary(session),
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
        ids = flown_ids(session) or sorted(session.fleet.vehicles)
        n = len(ids)
        summary = {"mission": mission.name, "vehicles": mission.vehicles.count,
                   "completed": False, "duration_s": 0.0, "coverage_fraction": 0.0,
                   "min_separation_m": None, "max_speed_mps": None, "vehicles_lost": ids,
                   "final_cvt_error_m": None, **more}
        write_summary(out, summary)
        write_trajectory(out, Track(np.zeros(0), np.zeros((0, n, 3)), np.zeros((0, n, 3)),
                                    np.zeros((0, n), dtype=bool), tuple(ids)))
        return summary
    from gcs_swarm.output.report import summarise, write_outputs  # matplotlib: load on use

    motion = session.loop.motion
    released = tuple(sorted(sid for sid, p in ph.plans.items() if p.released))
    more["vehicles_released"] = list(released)
    summary = summarise(mission, motion, track, final_centroids(session, track.system_ids),
                        completed=completed, released=released, extra=more)
    if plots:
        write_outputs(out, mission, motion, track, summary, tlog_path=out / "flight.tlog")
    else:
        write_summary(out, summary)
        write_trajectory(out, track)
    return summary


@dataclass(frozen=True)
class FlyPlan:
    """Everything `run_fly` decided before flying. ``lockstep``: the vehicles are a lockstep
    simulator (the built-in one, or ``--connect`` with ``--lockstep``); ``speed`` may then be
    inf (``--speed max``)."""

    mission: Mission
    urls: list[str]
    simulator: SimSpec | None
    signing_key: SigningKey | None
    speed: float
    out: Path
    lockstep: bool = False
    #: where the mission origin comes from when fly decides it (PX4's default for the
    #: built-in simulator); None: the mission's ``origin:``, or a vehicle's home later
    origin_source: str | None = None
    #: ``--web``: where the live page is served (None: no page); ``--web-tiles``: the online
    #: tile layer's URL template (None: none)
    web: Endpoint | None = None
    web_tiles: str | None = None


def parse_speed(value: object) -> float:
    """``--speed``: a positive number, or ``max`` (inf); ValueError otherwise."""
    if isinstance(value, str) and value.strip().lower() == "max":
        return math.inf
    try:
        speed = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"--speed must be a positive number or 'max', got {value!r}") from None
    if not speed > 0:
        raise ValueError(f"--speed must be a positive number or 'max', got {value!r}")
    return speed


def plan_fly(args: argparse.Namespace, mission: Mission) -> FlyPlan:
    """Resolve URLs, the built-in simulator, key, speed and lockstep; ValueError for bad
    values.

    Optional attributes used by tests and scripts (no CLI flags): ``sim_ports``
    (api_port_base, remote_port_base) of the built-in simulator; ``lockstep = False`` runs
    the built-in simulator free (on two clocks, as before lockstep: for comparisons).
    """
    key = SigningKey.from_hex(args.signing_key) if getattr(args, "signing_key", None) else None
    speed = parse_speed(getattr(args, "speed", 1.0) or 1.0)
    out = Path(getattr(args, "out", None) or ".")
    urls = list(getattr(args, "connect", None) or mission.connections)
    lockstep = bool(getattr(args, "lockstep", None))
    sim = None
    origin_source = None
    if not urls:
        lockstep = getattr(args, "lockstep", None) is not False
        if mission.origin is None:
            origin_source = "PX4's default origin (the built-in simulator's)"
        origin = mission.origin or PX4_DEFAULT_ORIGIN
        mission = dataclasses.replace(mission, origin=origin)
        ports = SimPorts(*getattr(args, "sim_ports", None) or (14580, 14540))
        sim = SimSpec(np.asarray(mission.vehicles.initial_positions_m, dtype=float), origin,
                      speed=speed, ports=ports, seed=mission.seed,
                      signing_key_hex=getattr(args, "signing_key", None), lockstep=lockstep,
                      links=mission.links)
        urls = ports.listen_urls(mission.vehicles.count)
    if math.isinf(speed) and not lockstep:
        raise ValueError("--speed max needs a lockstep simulator (the built-in one, or "
                         "--connect to sim-bridge --lockstep with --lockstep)")
    web, tiles = _web_options(args)
    return FlyPlan(mission, urls, sim, key, speed, out, lockstep, origin_source, web, tiles)


def _web_options(args: argparse.Namespace) -> tuple[Endpoint | None, str | None]:
    """``--web`` and ``--web-tiles``: the page's endpoint and tile template; ValueError for
    bad values."""
    text = getattr(args, "web", None)
    if text is None:
        return None, None
    from gcs_swarm.web.server import DEFAULT_TILES, parse_endpoint

    tiles = getattr(args, "web_tiles", None)
    if tiles is None:
        tiles = DEFAULT_TILES
    elif tiles.strip().lower() in ("", "none", "off"):
        tiles = None
    elif not tiles.startswith(("http://", "https://")) or "{z}" not in tiles:
        raise ValueError(f"--web-tiles wants an http(s) URL template with {{z}}/{{x}}/{{y}}, "
                         f"or none; got {tiles!r}")
    return parse_endpoint(str(text)), tiles


async def start_web(plan: FlyPlan, app: FlyApp) -> WebServer:
    """The live page's server for ``app``'s session (`gcs_swarm.web`), listening; WebError if
    it cannot. Off loopback it gets a fresh token, printed with its address."""
    from gcs_swarm.web.feed import SessionFeed
    from gcs_swarm.web.server import WebServer

    assert plan.web is not None
    clock = app.clock
    feed = SessionFeed(app.session, clock.now_s, wall_s=clock.wall_s,
                       link_quality=app.core.link_quality, submit=app.request)
    token = WebServer.new_token() if WebServer.needs_token(plan.web) else None
    server = WebServer(feed, plan.web, token=token, tiles=plan.web_tiles)
    await server.start()
    return server


def make_clock(plan: FlyPlan, gate: LockstepGate | None) -> Clock:
    """The run's clock: the lockstep simulator's time; a free-running simulator's (the
    built-in one without lockstep, or ``--connect`` at a speed-up); else wall time."""
    if gate is not None:
        return LockstepClock(gate, plan.speed)
    if plan.simulator is not None or plan.speed != 1.0:
        return VehicleClock(plan.speed)
    return MissionClock(plan.speed)


def run_fly(args: argparse.Namespace) -> int:
    """`gcs-swarm fly MISSION [--out DIR] [--connect URL ...] [--speed K] [--signing-key HEX]
    [--quiet] [--web [HOST:]PORT] [--web-tiles URL|none]`; returns DESIGN.md's exit code.

    SIGINT (Ctrl-C), SIGTERM and SIGHUP stop the run safely (`gcs_swarm.stopping`): the end
    action on every airborne vehicle, a wait for it bounded in wall time (a second signal
    skips it), every output written, the built-in simulator stopped last, exit status 1 and
    a sentence saying what happened. ``fly.log`` in the output directory logs the run.

    ``--web [HOST:]PORT`` serves the live page (`gcs_swarm.web`) from this event loop, bound
    before any vehicle is started (an address that cannot be had is exit 2); off loopback
    with a fresh token, printed with the address on stderr and in fly.log.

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
    try:
        plan = plan_fly(args, mission)
    except (ValueError, OSError, NotImplementedError, TransportError) as exc:
        return fail(str(exc), EXIT_BAD_INPUT)
    # the partition kernels load before the control loop, which must never wait; with a
    # lockstep simulator, while it starts (no simulated time passes before the first tick)
    warm_beside_sim = plan.simulator is not None and plan.lockstep
    if not warm_beside_sim:
        prepare_kernels(Console(quiet=quiet))
    try:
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
        if plan.origin_source is not None:
            session.phases.origin_source = plan.origin_source
        gate = (LockstepGate(range(1, n + 1) if plan.simulator else None,
                             1.0 / session.tick_rate_hz) if plan.lockstep else None)
        clock = make_clock(plan, gate)
        tlog = TlogWriter(plan.out / "flight.tlog")
        app = FlyApp(session, plan.urls, clock, tlog, plan.signing_key, lockstep=gate)
    except (ValueError, OSError, NotImplementedError, TransportError) as exc:
        return fail(str(exc), EXIT_BAD_INPUT)
    view = FlyView(session, clock.now_s, Console(quiet=quiet), live=not quiet)
    view.link_quality = app.core.link_quality
    keys = operator_keys(view, app)
    if plan.simulator is not None:
        pace = "as fast as possible" if math.isinf(plan.speed) else f"at {plan.speed:g}x"
        step = "in lockstep" if plan.lockstep else "free-running"
        view.say(f"starting the built-in simulator: {n} vehicles {pace} {step}, origin "
                 f"({plan.simulator.origin.lat_deg:.6f}, {plan.simulator.origin.lon_deg:.6f}, "
                 f"{plan.simulator.origin.alt_m:g} m)")
    stops = StopSignals()
    wall0 = time.monotonic()
    with RunLog(plan.out / "fly.log") as run_log:
        run_log_info(f"fly {plan.mission.name}: {n} vehicles, speed {plan.speed:g}"
                     f"{', lockstep' if plan.lockstep else ''}, links {plan.urls}, outputs in "
                     f"{plan.out}")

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
            # everything loaded so far (numpy, scipy, pymavlink, the mission) lives for the
            # whole run: out of the collector's reach, a full collection cannot pause the
            # control loop for tens of ms (at --speed 5, 0.2 s of wall time is PX4's 1 s
            # offboard timeout)
            gc.collect()
            gc.freeze()
            clock.start()  # before any frame can arrive (frames are stamped with the clock)
            await app.open()  # bind before the vehicles start talking
            web: WebServer | None = None
            if plan.web is not None:  # listening before any vehicle flies, or no flight
                try:
                    web = await start_web(plan, app)
                except BaseException:
                    await app.close()
                    raise
                where = "" if web.token is None else (
                    " (the token in it is needed; listening on every interface: another"
                    " machine uses this one's address)" if plan.web.host in ("0.0.0.0", "::")
                    else " (the token in it is needed)")
                err.print(f"web view: {escape(web.url)}{where}", highlight=False, soft_wrap=True)
                run_log_info(f"web view: {web.url}")
            sim = BuiltinSimulator(plan.simulator, plan.out) if plan.simulator else None
            sim_exit: asyncio.Future[int] | None = None
            warm = (asyncio.get_running_loop().run_in_executor(
                None, prepare_kernels, Console(quiet=quiet)) if warm_beside_sim else None)
            try:
                if sim is not None:
                    try:
                        started = await start_simulator(sim)
                        if warm is not None:
                            await warm
                            gc.collect()  # what the kernels loaded lives for the run too
                            gc.freeze()
                    except BaseException:
                        await app.close()
                        raise
                    if not started:
                        await app.close()
                        return EXIT_NOT_COMPLETED, begin_stop(
                            session, clock.now_s(), stops.received[0], stop_timeout_s)
                    sim_exit = asyncio.ensure_future(sim.wait_exit())
                with view, keys or contextlib.nullcontext():
                    run = asyncio.ensure_future(app.run(view.refresh))
                    report = await supervise(run, session, clock.now_s, stops,
                                             timeout_s=stop_timeout_s, sim_exit=sim_exit,
                                             on_poll=poll)
                    code = EXIT_NOT_COMPLETED if run.cancelled() else run.result()
                    return (EXIT_NOT_COMPLETED if report is not None else code), report
            finally:
                if web is not None:  # the page gets the last state
                    await web.close()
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
            except (TransportError, WebError) as exc:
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
            extra: dict[str, Any] = {
                "mission_file": str(Path(args.mission).resolve()),  # (`watch` replays it)
                "speed": "max" if math.isinf(plan.speed) else plan.speed,
                "lockstep": plan.lockstep, "simulator": plan.simulator is not None,
                "stream_requests": app.core.streams.summary(),
                "links": app.link_summary(),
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
