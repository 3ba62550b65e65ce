"""The simulator's world loop and its asyncio host.

``World`` is the synchronous core: one physics + flight-controller step at ``physics_rate_hz``
(250 Hz), the autopilots' ``update`` every ``autopilot_every`` steps (125 Hz), incoming
messages handed to the addressed autopilot at the next step, outgoing ones packed by the
vehicle's own codec and put through its link model (silent / loss / delay from the autopilot,
loss drawn from a seeded generator). It never reads the wall clock.

``SimBridge`` owns the UDP endpoints and one asyncio task that paces ``World.step`` against
``SimClock`` (sim time = speed x wall time) and, with ``lockstep``, against the ground
station's grants (`sim_bridge.lockstep`). Use it from Python as
``async with SimBridge(SimConfig(count=3)) as sim: await sim.wait_until(...)``.
"""

from __future__ import annotations

import asyncio
import functools
import heapq
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Literal, Protocol

import numpy as np
import pymap3d

from gcs_swarm.mavlink import Frame, MAVLinkMessage, Packer, SigningKey
from sim_bridge.clock import SimClock
from sim_bridge.endpoint import PortPlan, VehicleEndpoint
from sim_bridge.failures import FailureEvent
from sim_bridge.flight.types import ControlTarget, FleetState, FloatArray
from sim_bridge.link_model import LinkChannel, LinkPlan, LinkRule
from sim_bridge.lockstep import SIM_LOCKSTEP_GRANT, STATUS_REPEAT_WALL_S, LockstepGrants

log = logging.getLogger("sim_bridge")

#: PX4 SITL's default home (Zurich), degrees and metres AMSL.
PX4_DEFAULT_ORIGIN = (47.397742, 8.545594, 488.0)


class AutopilotLike(Protocol):
    """What the world needs from an autopilot core (``sim_bridge.autopilot.core.Autopilot``)."""

    @property
    def link_silent(self) -> bool: ...
    @property
    def link_loss_fraction(self) -> float: ...
    @property
    def link_delay_s(self) -> float: ...
    def handle_message(self, msg: Any, now_s: float) -> list[Any]: ...
    def update(self, now_s: float, state: FleetState, i: int) -> list[Any]: ...
    def write_target(self, target: ControlTarget, i: int) -> None: ...
    def inject(self, failure: Any, now_s: float) -> Any: ...


class DynamicsLike(Protocol):
    """What the world needs from a flight-dynamics backend."""

    state: FleetState

    def step(self, rotor_thrust_cmd_n: FloatArray, dt_s: float) -> None: ...
    def set_motors_enabled(self, mask: Any) -> None: ...


class ControllerLike(Protocol):
    """What the world needs from the flight controller."""

    def compute(self, state: FleetState, target: ControlTarget, dt_s: float) -> FloatArray: ...


def grid_spawn(count: int, spacing_m: float) -> FloatArray:
    """(count,3) ENU spawn points [m] on a square grid, row by row from the origin."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if not (spacing_m > 0 and math.isfinite(spacing_m)):
        raise ValueError(f"grid spacing must be a positive number of metres, got {spacing_m}")
    side = math.ceil(math.sqrt(count))
    k = np.arange(count)
    return np.stack([(k % side) * spacing_m, (k // side) * spacing_m, np.zeros(count)], axis=1)


@dataclass(frozen=True)
class SimConfig:
    """Everything ``sim-bridge`` is started with (validated by the CLI or by the caller).

    ``spawn_enu_m`` (N,3) world ENU metres (default: grid of 3 m); ``origin`` (lat deg, lon deg,
    alt m AMSL) of the world frame; each vehicle's own NED origin is its spawn point.
    ``lockstep``: step only as far as the ground station grants (`sim_bridge.lockstep`);
    ``speed`` may then be inf (no wall-clock pace).
    """

    count: int
    speed: float = 1.0
    fdm: Literal["rigid", "jsbsim"] = "rigid"
    origin: tuple[float, float, float] = PX4_DEFAULT_ORIGIN
    spawn_enu_m: tuple[tuple[float, float, float], ...] | None = None
    gcs_mirror: bool = False
    signing_key: SigningKey | None = None
    seed: int = 0
    failures: tuple[FailureEvent, ...] = ()
    ports: PortPlan = field(default_factory=PortPlan)
    physics_rate_hz: float = 250.0
    autopilot_every: int = 2
    lockstep: bool = False
    #: vehicle instance i has MAVLink system id sysid_base + i (PX4's start.sh SYSID_BASE)
    sysid_base: int = 1
    #: link faults (`sim_bridge.link_model`), seeded by ``seed``
    links: tuple[LinkRule, ...] = ()

    def __post_init__(self) -> None:
        if math.isinf(self.speed) and not self.lockstep:
            raise ValueError("an unpaced simulator (speed inf, --speed max) needs --lockstep")
        if self.count < 1 or self.count > 254:
            raise ValueError(f"count must be 1..254 (MAVLink system ids), got {self.count}")
        last = self.sysid_base + self.count - 1
        if self.sysid_base < 1 or last > 254:
            raise ValueError(f"system ids {self.sysid_base}..{last} are not all in 1..254")
        if self.spawn_enu_m is not None and len(self.spawn_enu_m) != self.count:
            raise ValueError(f"{len(self.spawn_enu_m)} spawn points for {self.count} vehicles")
        for event in self.failures:
            if not self.sysid_base <= event.sys_id <= last:
                raise ValueError(f"--fail for system id {event.sys_id}, but vehicles are "
                                 f"{self.sysid_base}..{last}")
        for sid in LinkPlan(self.links).sys_ids():
            if not self.sysid_base <= sid <= last:
                raise ValueError(f"--link for system id {sid}, but vehicles are "
                                 f"{self.sysid_base}..{last}")

    def sys_id(self, instance: int) -> int:
        """The MAVLink system id of vehicle ``instance`` (0-based)."""
        return self.sysid_base + instance

    def spawn_array(self) -> FloatArray:
        """(N,3) spawn points in world ENU metres."""
        if self.spawn_enu_m is None:
            return grid_spawn(self.count, 3.0)
        return np.array(self.spawn_enu_m, dtype=float).reshape(self.count, 3)


@dataclass
class LinkStats:
    """Per-vehicle link-model counters (packets)."""

    tx_sent: int = 0
    tx_dropped: int = 0
    rx_delivered: int = 0
    rx_dropped: int = 0
    misaddressed: int = 0


class World:
    """N vehicles: dynamics, controller and autopilots stepped together at a fixed rate.

    ``send(i, raw)`` is called for every packet vehicle i puts on its link; ``receive(i,
    frames)`` queues what arrived on vehicle i's link for the next step.
    """

    def __init__(
        self,
        *,
        fdm: DynamicsLike,
        controller: ControllerLike,
        autopilots: Sequence[AutopilotLike],
        packers: Sequence[Packer],
        send: Callable[[int, bytes], None],
        clock: SimClock,
        link_rng: np.random.Generator,
        failures: Sequence[FailureEvent] = (),
        physics_rate_hz: float = 250.0,
        autopilot_every: int = 2,
        links: LinkPlan | None = None,
    ) -> None:
        n = len(autopilots)
        if len(packers) != n:
            raise ValueError("one packer per autopilot")
        if autopilot_every < 1:
            raise ValueError("autopilot_every must be >= 1")
        self.fdm = fdm
        self.controller = controller
        self.autopilots = list(autopilots)
        self.packers = list(packers)
        #: vehicle i's MAVLink system id (its packer's)
        self.sys_ids = [pk.sys_id for pk in self.packers]
        self.n = n
        self.clock = clock
        self.dt_s = 1.0 / physics_rate_hz
        self.autopilot_every = autopilot_every
        self.target = ControlTarget(n)
        self.steps = 0
        self.link_stats = [LinkStats() for _ in range(n)]
        self._send = send
        self._rng = link_rng
        self._failures = sorted(failures, key=lambda e: e.at_s)
        self._motors_enabled = np.ones(n, dtype=bool)
        self._inbox: list[tuple[int, MAVLinkMessage]] = []
        # (release_s, tiebreak, instance, payload): delayed raw packets out / messages in
        self._tx_delayed: list[tuple[float, int, int, bytes]] = []
        self._rx_delayed: list[tuple[float, int, int, MAVLinkMessage]] = []
        self._tiebreak = 0
        # the configured link faults (`link_model`), per vehicle: None where the link is clean
        plan = links or LinkPlan()
        self.links_up = [plan.channel(sid, "up") for sid in self.sys_ids]
        self.links_down = [plan.channel(sid, "down") for sid in self.sys_ids]
        self._up: list[LinkChannel | None] = [c if c.faults.active else None
                                              for c in self.links_up]
        self._down: list[LinkChannel | None] = [c if c.faults.active else None
                                                for c in self.links_down]

    @property
    def state(self) -> FleetState:
        """The fleet's current rigid-body state (world ENU)."""
        return self.fdm.state

    def receive(self, instance: int, frames: list[Frame]) -> None:
        """Queue decoded frames that arrived on vehicle ``instance``'s link."""
        inbox = self._inbox
        for frame in frames:
            if frame.msg is not None:
                inbox.append((instance, frame.msg))

    def step(self) -> None:
        """Advance the world by one physics step."""
        now_s = self.clock.now_s
        if self._failures and self._failures[0].at_s <= now_s:
            self._apply_failures(now_s)
        if self._tx_delayed:
            self._release_tx(now_s)
        if self._rx_delayed:
            self._release_rx(now_s)
        if self._inbox:
            inbox, self._inbox = self._inbox, []
            for i, msg in inbox:
                self._arrive(i, msg, now_s)
        if self.steps % self.autopilot_every == 0:
            state = self.fdm.state
            target = self.target
            for i, ap in enumerate(self.autopilots):
                out = ap.update(now_s, state, i)
                ap.write_target(target, i)
                if out:
                    self._emit(i, out, now_s)
        cmd = self.controller.compute(self.fdm.state, self.target, self.dt_s)
        self.fdm.step(cmd, self.dt_s)
        self.clock.advance(self.dt_s)
        self.steps += 1

    # -- failures --------------------------------------------------------------------------

    def _apply_failures(self, now_s: float) -> None:
        from sim_bridge.autopilot.failures import FailureKind

        while self._failures and self._failures[0].at_s <= now_s:
            event = self._failures.pop(0)
            i = self.sys_ids.index(event.sys_id)
            log.info("t=%.3f s: %s on system id %d", now_s, event.failure.kind.value,
                     event.sys_id)
            self.autopilots[i].inject(event.failure, now_s)
            if event.failure.kind == FailureKind.KILL:
                self._motors_enabled[i] = False
                self.fdm.set_motors_enabled(self._motors_enabled.copy())

    # -- link model ------------------------------------------------------------------------

    def _arrive(self, i: int, msg: MAVLinkMessage, now_s: float) -> None:
        ap = self.autopilots[i]
        stats = self.link_stats[i]
        if ap.link_silent or (
            ap.link_loss_fraction > 0.0 and self._rng.random() < ap.link_loss_fraction
        ):
            stats.rx_dropped += 1
            return
        delay_s = ap.link_delay_s
        channel = self._up[i]
        if channel is not None:
            arrivals = channel.transmit(now_s)
            if not arrivals:
                stats.rx_dropped += 1
            for at_s in arrivals:
                self._arrive_at(i, msg, at_s + delay_s, now_s)
            return
        self._arrive_at(i, msg, now_s + delay_s, now_s)

    def _arrive_at(self, i: int, msg: MAVLinkMessage, at_s: float, now_s: float) -> None:
        if at_s > now_s:
            self._tiebreak += 1
            heapq.heappush(self._rx_delayed, (at_s, self._tiebreak, i, msg))
        else:
            self._deliver(i, msg, now_s)

    def _deliver(self, i: int, msg: MAVLinkMessage, now_s: float) -> None:
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sys_ids[i]):
            # each vehicle has its own socket, as each PX4 instance does: not for us
            self.link_stats[i].misaddressed += 1
            return
        self.link_stats[i].rx_delivered += 1
        replies = self.autopilots[i].handle_message(msg, now_s)
        if replies:
            self._emit(i, replies, now_s)

    def _emit(self, i: int, msgs: list[MAVLinkMessage], now_s: float) -> None:
        ap = self.autopilots[i]
        stats = self.link_stats[i]
        if ap.link_silent:
            stats.tx_dropped += len(msgs)
            return
        loss = ap.link_loss_fraction
        delay_s = ap.link_delay_s
        packer = self.packers[i]
        channel = self._down[i]
        for msg in msgs:
            raw = packer.pack(msg)  # packed even if lost: receivers see the sequence gap
            if loss > 0.0 and self._rng.random() < loss:
                stats.tx_dropped += 1
                continue
            if channel is None:
                self._send_at(i, raw, now_s + delay_s, now_s)
                continue
            arrivals = channel.transmit(now_s)
            if not arrivals:
                stats.tx_dropped += 1
            for at_s in arrivals:
                self._send_at(i, raw, at_s + delay_s, now_s)

    def _send_at(self, i: int, raw: bytes, at_s: float, now_s: float) -> None:
        if at_s > now_s:
            self._tiebreak += 1
            heapq.heappush(self._tx_delayed, (at_s, self._tiebreak, i, raw))
            return
        self.link_stats[i].tx_sent += 1
        self._send(i, raw)

    def _release_tx(self, now_s: float) -> None:
        queue = self._tx_delayed
        while queue and queue[0][0] <= now_s:
            _, _, i, raw = heapq.heappop(queue)
            if self.autopilots[i].link_silent:
                self.link_stats[i].tx_dropped += 1
                continue
            self.link_stats[i].tx_sent += 1
            self._send(i, raw)

    def _release_rx(self, now_s: float) -> None:
        queue = self._rx_delayed
        while queue and queue[0][0] <= now_s:
            _, _, i, msg = heapq.heappop(queue)
            self._deliver(i, msg, now_s)


def vehicle_origins(
    spawn_enu_m: FloatArray, origin: tuple[float, float, float]
) -> list[tuple[float, float, float]]:
    """Geodetic (lat deg, lon deg, alt m AMSL) of each spawn point (WGS-84, pymap3d)."""
    lat0, lon0, alt0 = origin
    lat, lon, alt = pymap3d.enu2geodetic(
        spawn_enu_m[:, 0], spawn_enu_m[:, 1], spawn_enu_m[:, 2], lat0, lon0, alt0
    )
    return [
        (float(a), float(b), float(c))
        for a, b, c in zip(np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt), strict=True)
    ]


def build_world(config: SimConfig, send: Callable[[int, bytes], None], clock: SimClock) -> World:
    """Wire the real flight dynamics, controller and autopilots for a configuration."""
    from sim_bridge.autopilot.core import Autopilot, VehicleIdentity
    from sim_bridge.flight.control import FlightController
    from sim_bridge.flight.fleet import make_fleet

    spawn = config.spawn_array()
    seeds = np.random.SeedSequence(config.seed).spawn(config.count + 2)
    fdm = make_fleet(
        config.fdm,
        spawn,
        physics_rate_hz=config.physics_rate_hz,
        rng=np.random.default_rng(seeds[0]),
    )
    controller = FlightController(fdm.params, config.count)
    origins = vehicle_origins(spawn, config.origin)
    autopilots = []
    packers = []
    for i in range(config.count):
        identity = VehicleIdentity(
            instance=i,
            system_id=config.sys_id(i),
            spawn_enu_m=(float(spawn[i, 0]), float(spawn[i, 1]), float(spawn[i, 2])),
            origin_lat_deg=origins[i][0],
            origin_lon_deg=origins[i][1],
            origin_alt_m=origins[i][2],
        )
        autopilots.append(Autopilot(identity, rng=np.random.default_rng(seeds[2 + i])))
        packers.append(Packer(config.sys_id(i), 1, signing_key=config.signing_key))
    for i, ap in enumerate(autopilots):  # ATTITUDE_TARGET in every mode, as PX4 reports it
        ap.telemetry.controller_attitude = functools.partial(controller.attitude_setpoint, i)
    return World(
        fdm=fdm,
        controller=controller,
        autopilots=autopilots,
        packers=packers,
        send=send,
        clock=clock,
        link_rng=np.random.default_rng(seeds[1]),
        failures=config.failures,
        physics_rate_hz=config.physics_rate_hz,
        autopilot_every=config.autopilot_every,
        links=LinkPlan(config.links, seed=config.seed),
    )


def _log_warm_up_failure(fut: asyncio.Future[None]) -> None:
    """A failed kernel load is logged (the numpy forms fly on: `kernels.usable`)."""
    if not fut.cancelled() and fut.exception() is not None:
        log.error("loading the flight kernels failed: %r", fut.exception())


WorldFactory = Callable[[SimConfig, Callable[[int, bytes], None], SimClock], World]


class SimBridge:
    """The running simulator: endpoints plus the paced world task, in the caller's loop.

    ``world_factory`` replaces ``build_world`` (tests use small fakes). ``clock``, ``state``,
    ``world`` and ``endpoints`` are available inside the ``async with`` block.
    """

    #: Wall seconds of stepping before the loop yields to socket I/O.
    BATCH_WALL_S = 0.005

    def __init__(self, config: SimConfig, *, world_factory: WorldFactory | None = None) -> None:
        self.config = config
        self.clock = SimClock(config.speed)
        self._world_factory = world_factory or build_world
        self.world: World | None = None
        self.endpoints: list[VehicleEndpoint] = []
        self._task: asyncio.Task[None] | None = None
        self._waiters: list[tuple[Callable[[], bool], asyncio.Future[None]]] = []
        self.slow_warning: str | None = None
        self.grants = (LockstepGrants([config.sys_id(i) for i in range(config.count)])
                       if config.lockstep else None)
        self._granted = asyncio.Event()
        self._warming: asyncio.Future[None] | None = None
        self._last_status: MAVLinkMessage | None = None

    # -- lifecycle -------------------------------------------------------------------------

    async def __aenter__(self) -> SimBridge:
        await self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()

    async def start(self) -> None:
        """Build the world, bind every endpoint, start the world task. OSError: port taken."""
        self.world = self._world_factory(self.config, self._send, self.clock)
        try:
            for i in range(self.config.count):
                self.endpoints.append(
                    VehicleEndpoint(
                        i,
                        self._on_frames if self.grants is not None else self.world.receive,
                        ports=self.config.ports,
                        signing_key=self.config.signing_key,
                        gcs_mirror=self.config.gcs_mirror,
                        coalesce=self.grants is not None,
                    )
                )
        except OSError:
            self._close_endpoints()
            raise
        for endpoint in self.endpoints:
            endpoint.start()
        if self._world_factory is build_world:
            # numba's import and the flight kernels' load (~0.5-1 s; a first-run compile
            # ~10 s) in the executor, while the caller prints its ready lines and the ground
            # station starts
            from sim_bridge.flight import kernels

            if kernels.AVAILABLE:
                self._warming = asyncio.get_running_loop().run_in_executor(
                    None, kernels.warm_up)
                self._warming.add_done_callback(_log_warm_up_failure)
        self.clock.start()
        run = self._run_lockstep() if self.grants is not None else self._run()
        self._task = asyncio.create_task(run, name="sim-bridge world")

    async def stop(self) -> None:
        """Stop the world task and close the endpoints (idempotent)."""
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
            self._task = None
        self._close_endpoints()
        for _, fut in self._waiters:
            if not fut.done():
                fut.cancel()
        self._waiters.clear()

    def _close_endpoints(self) -> None:
        for endpoint in self.endpoints:
            endpoint.close()
        self.endpoints = []

    async def run_forever(self) -> None:
        """Wait until the world task ends (it only ends by cancellation or an error)."""
        assert self._task is not None, "not started"
        await self._task

    # -- the paced loop --------------------------------------------------------------------

    def _step_batch(self, may_step: Callable[[float, float], bool]) -> None:
        """Step while the wall clock (``--speed``) and ``may_step(now_s, dt_s)`` allow, for at
        most BATCH_WALL_S of wall time (then the loop yields to socket I/O)."""
        world, clock = self.world, self.clock
        assert world is not None
        dt_s = world.dt_s
        batch_start = time.monotonic()
        ran = 0
        while may_step(clock.now_s, dt_s) and clock.now_s + dt_s <= clock.target_s() + 1e-9:
            world.step()
            ran += 1
            if time.monotonic() - batch_start > self.BATCH_WALL_S:
                break
        if ran:
            self._wake_waiters()

    async def _pace(self) -> None:
        """Wait for the wall clock's next step (warn once if the loop cannot keep up)."""
        clock = self.clock
        if clock.check_lag() and self.slow_warning is None:
            self.slow_warning = (
                f"sim-bridge: cannot keep up with --speed {self.config.speed:g}; "
                f"running at about {clock.real_time_factor():.1f}x real time"
            )
            log.warning(self.slow_warning)
        assert self.world is not None
        await asyncio.sleep(clock.wall_until_s(clock.now_s + self.world.dt_s))

    async def _warmed(self) -> None:
        """Lockstep: wait for the flight kernels (`start`) before the first step, every
        vehicle's status repeated meanwhile (a first-run compile takes seconds: the ground
        station hears the simulator alive, and the same seed flies the same kernels)."""
        if self._warming is not None:
            warming, self._warming = self._warming, None
            while not warming.done():
                await asyncio.wait({warming}, timeout=STATUS_REPEAT_WALL_S)
                if not warming.done() and self._last_status is not None:
                    # the last status again, not one for the new grant: not stepped there yet
                    self._send_status(self._last_status)
            self.clock.start()  # the wait is no lag: pacing starts at this step

    async def _run(self) -> None:
        def always(now_s: float, dt_s: float) -> bool:
            return True

        # free-running: no wait for the kernels, the numpy forms step until they are loaded
        while True:
            self._step_batch(always)
            await self._pace()

    async def _run_lockstep(self) -> None:
        """As ``_run``, but a step is taken only within the grants; at each grant reached,
        every vehicle reports its status (repeated while it waits for the next grant)."""
        grants, clock = self.grants, self.clock
        assert self.world is not None and grants is not None
        dt_s = self.world.dt_s
        while True:
            if self._warming is not None and grants.may_step(clock.now_s, dt_s):
                await self._warmed()  # statuses went out meanwhile: the ground station starts
            self._step_batch(grants.may_step)
            if grants.may_step(clock.now_s, dt_s):  # paced by --speed, or out of budget
                self._flush()
                await self._pace()
                continue
            if grants.status_due(clock.now_s):
                self._send_status()
            else:
                self._flush()
            self._granted.clear()
            try:
                async with asyncio.timeout(STATUS_REPEAT_WALL_S):  # no task, unlike wait_for
                    await self._granted.wait()
            except TimeoutError:
                self._send_status()  # a lost grant, or a ground station not yet listening
            clock.check_lag()  # time spent waiting for the ground station is no credit

    def _on_frames(self, instance: int, frames: list[Frame]) -> None:
        """Lockstep: grants to the world's gate, everything else to the world."""
        assert self.world is not None and self.grants is not None
        rest = []
        grants = self.grants
        for frame in frames:
            if frame.msg_id == SIM_LOCKSTEP_GRANT and frame.msg is not None:
                # wake the world once the smallest grant lets it step (not at every vehicle's)
                if grants.receive(instance, frame.msg) and grants.may_step(
                        self.clock.now_s, self.world.dt_s):
                    self._granted.set()
            else:
                rest.append(frame)
        if rest:
            self.world.receive(instance, rest)

    def _send_status(self, msg: MAVLinkMessage | None = None) -> None:
        """Every vehicle's SIM_LOCKSTEP_STATUS (``msg``; default: for the time reached and
        the grant), on its own link after all it sent so far (not through the link model:
        the handshake is the simulator's, not the radio's)."""
        world, grants = self.world, self.grants
        assert world is not None and grants is not None
        if msg is None:
            msg = grants.status(self.clock.now_s)
        self._last_status = msg
        for i, endpoint in enumerate(self.endpoints):
            endpoint.send(world.packers[i].pack(msg))
            endpoint.flush()

    def _flush(self) -> None:
        """Lockstep: send what the endpoints held (`VehicleEndpoint.coalesce`)."""
        for endpoint in self.endpoints:
            endpoint.flush()

    def _send(self, instance: int, raw: bytes) -> None:
        if instance < len(self.endpoints):
            self.endpoints[instance].send(raw)

    def _wake_waiters(self) -> None:
        if not self._waiters:
            return
        still = []
        for predicate, fut in self._waiters:
            if fut.done():
                continue
            try:
                hit = predicate()
            except Exception as exc:  # surface the test's own error in its await
                fut.set_exception(exc)
                continue
            if hit:
                fut.set_result(None)
            else:
                still.append((predicate, fut))
        self._waiters = still

    # -- helpers for callers and tests -----------------------------------------------------

    @property
    def state(self) -> FleetState:
        """Current fleet state (world ENU)."""
        assert self.world is not None, "not started"
        return self.world.state

    async def wait_until(self, predicate: Callable[[], bool], timeout_s: float) -> None:
        """Return once predicate() is true after some world step; TimeoutError after
        timeout_s wall seconds."""
        if predicate():
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._waiters.append((predicate, fut))
        try:
            await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            raise TimeoutError(
                f"condition not met within {timeout_s} s wall (sim time {self.clock.now_s:.2f} s)"
            ) from None

    async def wait_sim_time(self, sim_s: float, timeout_s: float) -> None:
        """Return once simulation time reaches sim_s."""
        await self.wait_until(lambda: self.clock.now_s >= sim_s, timeout_s)

    def ready_lines(self) -> list[str]:
        """One line per vehicle: system id, ports, spawn point."""
        spawn = self.config.spawn_array()
        lines = []
        for i, endpoint in enumerate(self.endpoints):
            host, port = endpoint.api_address
            rhost, rport = endpoint.api_remote
            x, y, z = (round(float(v), 2) for v in spawn[i])
            lines.append(
                f"vehicle {i + 1} ready: sysid {self.config.sys_id(i)} udp {host}:{port} -> "
                f"{rhost}:{rport} "
                f"spawn ({x}, {y}, {z})"
            )
        return lines

    def signing_summary(self) -> dict[str, int]:
        """Signing counters summed over all vehicles (empty when signing is off)."""
        total: dict[str, int] = {}
        for endpoint in self.endpoints:
            counters = endpoint.signing_counters
            if counters is None:
                continue
            for name, value in counters.as_dict().items():
                total[name] = total.get(name, 0) + value
        return total
