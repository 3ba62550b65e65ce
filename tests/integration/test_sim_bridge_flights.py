"""sim_bridge end to end over real UDP loopback: MAVSDK, raw pymavlink, signing, speed-up,
failure injection. The simulator runs in-process (``SimBridge``) on free ports; every wait is a
condition with a timeout."""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Callable, Coroutine
from typing import Any

import numpy as np
import pytest
from test_fly_helpers import free_port_bases

from gcs_swarm.mavlink import Frame, FrameParser, Packer, SigningKey
from sim_bridge.endpoint import PortPlan
from sim_bridge.failures import parse_fail
from sim_bridge.world import SimBridge, SimConfig

pytestmark = pytest.mark.integration

NAN = float("nan")
PX4_MODE_HOLD = (4 << 16) | (3 << 24)
PX4_MODE_OFFBOARD = 6 << 16


def _run(coro: Coroutine[Any, Any, None], timeout_s: float = 90.0) -> None:
    asyncio.run(asyncio.wait_for(coro, timeout_s))


def _free_plan(count: int) -> PortPlan:
    """Ports like PX4's layout but at a free offset, so parallel runs on the machine don't
    collide (the port rule itself is tested in tests/sim_bridge/endpoint)."""
    api, remote = free_port_bases(count)
    return PortPlan(api_port_base=api, remote_port_base=remote)


class RawClient:
    """A GCS on one plain UDP socket, built on our codec: talks to each vehicle's API port."""

    def __init__(self, plan: PortPlan, signing_key: SigningKey | None = None) -> None:
        self.plan = plan
        self.packer = Packer(245, 190, signing_key=signing_key)
        self.mav = self.packer.mav
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.parser = FrameParser()
        self.last: dict[tuple[int, str], Any] = {}
        self.frames: list[Frame] = []

    def start(self) -> None:
        asyncio.get_running_loop().add_reader(self.sock.fileno(), self._readable)

    def close(self) -> None:
        asyncio.get_running_loop().remove_reader(self.sock.fileno())
        self.sock.close()

    def _readable(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            for frame in self.parser.feed_datagram(data):
                if frame.msg is not None:
                    self.frames.append(frame)
                    self.last[(frame.sys_id, frame.msg.get_type())] = frame.msg

    def send(self, sys_id: int, msg: Any) -> bytes:
        raw = self.packer.pack(msg)
        self.sock.sendto(raw, ("127.0.0.1", self.plan.api_port(sys_id - 1)))
        return raw

    def command(self, sys_id: int, command: int, *params: float) -> None:
        p = list(params) + [NAN] * (7 - len(params))
        self.send(sys_id, self.mav.command_long_encode(sys_id, 1, command, 0, *p))

    def setpoint_ned(self, sys_id: int, north_m: float, east_m: float, down_m: float) -> None:
        self.send(
            sys_id,
            self.mav.set_position_target_local_ned_encode(
                0, sys_id, 1, 1, 0x09F8, north_m, east_m, down_m, 0, 0, 0, 0, 0, 0, 0.0, 0
            ),
        )

    def ack(self, sys_id: int, command: int) -> int | None:
        for frame in reversed(self.frames):
            m = frame.msg
            if frame.sys_id == sys_id and m.get_type() == "COMMAND_ACK" and m.command == command:
                return int(m.result)
        return None


async def _until(cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            raise TimeoutError(f"timed out waiting for {what}")
        await asyncio.sleep(0.01)


async def _command_acked(
    client: RawClient, sys_id: int, command: int, *params: float, timeout_s: float = 5.0
) -> int:
    """Send a command, retrying every 0.5 s wall like MAVSDK, until an ACK comes back."""
    client.frames = [f for f in client.frames if f.msg.get_type() != "COMMAND_ACK"]
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        client.command(sys_id, command, *params)
        try:
            await _until(lambda: client.ack(sys_id, command) is not None, 0.5, "ack")
        except TimeoutError:
            continue
        result = client.ack(sys_id, command)
        assert result is not None
        return result
    raise TimeoutError(f"no COMMAND_ACK for {command} from {sys_id}")


def _ned_of(sim: SimBridge, i: int) -> np.ndarray:
    """Vehicle i's position in its own local NED frame (origin = spawn point), m."""
    d = sim.state.pos_enu_m[i] - sim.config.spawn_array()[i]
    return np.array([d[1], d[0], -d[2]])


async def _raw_fly(
    sim: SimBridge, client: RawClient, sys_id: int, goal_ned: tuple[float, ...]
) -> None:
    """Arm, take off, offboard to goal (within 0.5 m), land, see the auto-disarm."""
    i = sys_id - 1
    client.send(sys_id, client.mav.heartbeat_encode(6, 8, 0, 0, 4, 3))  # so it answers us
    await _until(
        lambda: (
            (sys_id, "HOME_POSITION") in client.last
            or (sys_id, "GLOBAL_POSITION_INT") in client.last
        ),
        20,
        "position telemetry",
    )
    # arming is refused until the position estimate is valid: retry until ACCEPTED
    t_end = time.monotonic() + 30
    while await _command_acked(client, sys_id, 400, 1.0) != 0:
        assert time.monotonic() < t_end, "never armable"
        await asyncio.sleep(0.2)
    assert await _command_acked(client, sys_id, 22) == 0  # NAV_TAKEOFF (NaN = defaults)
    await sim.wait_until(lambda: -_ned_of(sim, i)[2] > 2.0, 60)
    for _ in range(5):  # stream a setpoint before asking for OFFBOARD (PX4's order)
        client.setpoint_ned(sys_id, *_ned_of(sim, i))
        await asyncio.sleep(0.02)

    async def stream() -> None:
        while True:
            client.setpoint_ned(sys_id, *goal_ned)
            await asyncio.sleep(0.05)

    streamer = asyncio.create_task(stream())
    try:
        assert await _command_acked(client, sys_id, 176, 1, 6, 0) == 0  # DO_SET_MODE OFFBOARD
        await _until(
            lambda: client.last[(sys_id, "HEARTBEAT")].custom_mode == PX4_MODE_OFFBOARD,
            5,
            "OFFBOARD in HEARTBEAT",
        )
        await sim.wait_until(lambda: np.linalg.norm(_ned_of(sim, i) - goal_ned) < 0.5, 60)

        def telemetry_agrees() -> bool:
            lpn = client.last[(sys_id, "LOCAL_POSITION_NED")]
            return math.dist((lpn.x, lpn.y, lpn.z), goal_ned) < 0.7

        # the vehicle holds its (EKF-like, noisy) estimate at the goal: the telemetry agrees
        # once it has settled
        await _until(telemetry_agrees, 10, "LOCAL_POSITION_NED near the goal")
    finally:
        streamer.cancel()
    assert await _command_acked(client, sys_id, 21) == 0  # NAV_LAND
    await _until(lambda: not client.last[(sys_id, "HEARTBEAT")].base_mode & 128, 60, "disarm")
    assert sim.state.on_ground[i]


def test_mavsdk_flies_vehicle_0_of_3() -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def main() -> None:
        plan = _free_plan(3)
        # MAVSDK's timeouts are wall-clock (0.5 s acks, 3 s heartbeat): modest speed-up only
        async with SimBridge(SimConfig(count=3, speed=2.0, ports=plan)) as sim:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                await mavsdk.add_any_connection(f"udpin://0.0.0.0:{plan.remote_port_base}")
                system = await mavsdk.first_autopilot(timeout_s=10.0)
                assert system is not None and await system.get_system_id() == 1
                telemetry = TelemetryAsync(system)
                action = ActionAsync(system)
                offboard = OffboardAsync(system)
                async with asyncio.timeout(30):
                    async for health in telemetry.subscribe_health():
                        if (
                            health.is_local_position_ok
                            and health.is_global_position_ok
                            and health.is_home_position_ok
                            and health.is_armable
                        ):
                            break
                await action.arm()
                await action.takeoff()
                await sim.wait_until(lambda: -_ned_of(sim, 0)[2] > 2.0, 40)
                await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -2.5, 0.0))
                await offboard.start()
                await offboard.set_position_ned(PositionNedYaw(5.0, 0.0, -3.0, 0.0))
                await sim.wait_until(
                    lambda: np.linalg.norm(_ned_of(sim, 0) - (5.0, 0.0, -3.0)) < 0.5, 40
                )
                async with asyncio.timeout(10):
                    async for pv in telemetry.subscribe_position_velocity_ned():
                        p = pv.position
                        if math.dist((p.north_m, p.east_m, p.down_m), (5, 0, -3)) < 0.6:
                            break
                await offboard.stop()
                await action.land()
                async with asyncio.timeout(60):
                    async for armed in telemetry.subscribe_armed():
                        if not armed:
                            break
                assert sim.state.on_ground[0]
                # the other two vehicles never moved
                for i in (1, 2):
                    assert np.linalg.norm(_ned_of(sim, i)) < 0.05

    _run(main(), 150)


def test_raw_pymavlink_flies_each_vehicle_by_system_id() -> None:
    async def main() -> None:
        plan = _free_plan(3)
        async with SimBridge(SimConfig(count=3, speed=5.0, ports=plan)) as sim:
            client = RawClient(plan)
            client.start()
            try:
                client.send(3, client.mav.heartbeat_encode(6, 8, 0, 0, 4, 3))
                await _raw_fly(sim, client, 3, (4.0, -2.0, -3.0))  # vehicle 2 on its own port
                for i in (0, 1):
                    assert np.linalg.norm(_ned_of(sim, i)) < 0.05  # the others stayed put
                await _raw_fly(sim, client, 1, (5.0, 0.0, -3.0))
                assert {f.sys_id for f in client.frames} == {1, 3}
            finally:
                client.close()

    _run(main(), 120)


def test_signing_a_keyed_client_flies_the_rest_is_rejected_and_counted() -> None:
    key = SigningKey(bytes.fromhex("42" * 32))

    async def main() -> None:
        plan = _free_plan(1)
        async with SimBridge(SimConfig(count=1, speed=5.0, ports=plan, signing_key=key)) as sim:
            good = RawClient(plan, signing_key=key)
            unsigned = RawClient(plan)
            wrong = RawClient(plan, signing_key=SigningKey(b"\x13" * 32))
            for c in (good, unsigned, wrong):
                c.start()
            try:
                good.send(1, good.mav.heartbeat_encode(6, 8, 0, 0, 4, 3))
                await _until(lambda: (1, "HEARTBEAT") in good.last, 10, "signed heartbeat")
                assert good.frames[-1].signed
                counters = sim.endpoints[0].signing_counters
                assert counters is not None
                for c in (unsigned, wrong):
                    for _ in range(3):
                        c.command(1, 400, 1.0, 21196.0)  # forced arm: would act at once
                await sim.wait_until(
                    lambda: counters.unsigned_rejected >= 3 and counters.badsig_rejected >= 3, 10
                )
                await sim.wait_sim_time(sim.clock.now_s + 1.0, 10)
                assert not good.last[(1, "HEARTBEAT")].base_mode & 128  # not armed
                # the keyed client flies
                t_end = time.monotonic() + 30
                while await _command_acked(good, 1, 400, 1.0) != 0:
                    assert time.monotonic() < t_end
                    await asyncio.sleep(0.2)
                assert await _command_acked(good, 1, 22) == 0
                await sim.wait_until(lambda: -_ned_of(sim, 0)[2] > 2.0, 40)
                # a replay of a packet that was accepted is rejected
                disarm = good.send(
                    1, good.mav.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0)
                )
                await _until(lambda: good.ack(1, 400) is not None, 5, "disarm ack")
                replays_before = counters.replay_rejected
                good.sock.sendto(disarm, ("127.0.0.1", plan.api_port(0)))
                await sim.wait_until(lambda: counters.replay_rejected > replays_before, 10)
            finally:
                for c in (good, unsigned, wrong):
                    c.close()

    _run(main(), 90)


async def _scripted_takeoff(speed: float, sim_end_s: float) -> tuple[np.ndarray, float]:
    """Arm + take off at a fixed sim time; return (times, altitude) samples after takeoff."""
    plan = _free_plan(1)
    async with SimBridge(SimConfig(count=1, speed=speed, seed=3, ports=plan)) as sim:
        client = RawClient(plan)
        client.start()
        try:
            await sim.wait_sim_time(1.5, 30)
            t_wall0 = time.monotonic()
            t_end = time.monotonic() + 30
            while await _command_acked(client, 1, 400, 1.0) != 0:
                assert time.monotonic() < t_end
                await asyncio.sleep(0.05)
            assert await _command_acked(client, 1, 22) == 0
            samples: list[tuple[float, float]] = []

            def record() -> bool:
                samples.append((sim.clock.now_s, float(sim.state.pos_enu_m[0, 2])))
                return sim.clock.now_s >= sim_end_s

            await sim.wait_until(record, 60)
            wall_s = time.monotonic() - t_wall0
        finally:
            client.close()
    data = np.array(samples)
    # align on the (interpolated) moment the climb passes 0.5 m: the command's arrival time in
    # sim time depends on wall-clock latency x speed, the physics after it must not
    k = int(np.argmax(data[:, 1] > 0.5))
    (t0, z0), (t1, z1) = data[k - 1], data[k]
    lift_s = t0 + (0.5 - z0) * (t1 - t0) / (z1 - z0)
    return np.column_stack([data[:, 0] - lift_s, data[:, 1]]), wall_s


def test_speed_10_gives_the_speed_1_trajectory_in_a_tenth_of_the_time() -> None:
    async def main() -> None:
        # PX4's take-off: COM_SPOOLUP_TIME and the MPC_TKO_RAMP_T ramp lift off ~3 s after arming
        slow, wall_1 = await _scripted_takeoff(1.0, 10.0)
        fast, wall_10 = await _scripted_takeoff(10.0, 10.0)
        t = np.linspace(-0.2, min(slow[-1, 0], fast[-1, 0]) - 0.1, 40)
        z_slow = np.interp(t, slow[:, 0], slow[:, 1])
        z_fast = np.interp(t, fast[:, 0], fast[:, 1])
        assert z_slow.max() > 2.0  # it really climbed
        # 0.05 m, plus the EKF-like slow altitude error (sigma 0.3 m, tau 30 s: the vehicle
        # holds its estimate), a function of sim time that differs between the two runs'
        # command times (up to ~0.5 s of sim time apart: <= 0.07 m)
        assert np.max(np.abs(z_slow - z_fast)) < 0.05 + 0.07
        assert wall_10 / wall_1 < 0.35, (wall_1, wall_10)

    _run(main(), 60)


def test_kill_and_link_loss_injection() -> None:
    async def main() -> None:
        plan = _free_plan(2)
        # killed while climbing: PX4's take-off (spool-up + ramp) lifts off ~3 s after arming
        failures = (parse_fail("2:kill@9s"), parse_fail("1:link-loss=30%@0s"))
        config = SimConfig(count=2, speed=5.0, ports=plan, failures=failures, seed=11)
        async with SimBridge(config) as sim:
            client = RawClient(plan)
            client.start()
            try:
                client.send(2, client.mav.heartbeat_encode(6, 8, 0, 0, 4, 3))
                t_end = time.monotonic() + 30
                while await _command_acked(client, 2, 400, 1.0) != 0:
                    assert time.monotonic() < t_end
                    await asyncio.sleep(0.1)
                assert await _command_acked(client, 2, 22) == 0
                heartbeat_times: list[float] = []
                z_at_kill: list[float] = []
                vz_after_kill: list[float] = []
                seen = 0

                def log_heartbeats() -> bool:
                    nonlocal seen
                    for f in client.frames[seen:]:
                        if f.sys_id == 2 and f.msg_id == 0:
                            heartbeat_times.append(sim.clock.now_s)
                    seen = len(client.frames)
                    if sim.clock.now_s < 9.0:
                        z_at_kill[:] = [float(sim.state.pos_enu_m[1, 2])]
                    else:
                        vz_after_kill.append(float(sim.state.vel_enu_m_s[1, 2]))
                    return sim.clock.now_s > 12.0

                await sim.wait_until(log_heartbeats, 30)
                assert heartbeat_times and 8.0 <= max(heartbeat_times) <= 9.3
                world = sim.world
                assert world is not None
                # it was flying when killed, then fell (free fall from >= 1 m: |vz| > 3 m/s)
                assert z_at_kill[0] > 1.0
                assert min(vz_after_kill) < -3.0
                assert sim.state.pos_enu_m[1, 2] < 0.1
                # vehicle 1 (30 % loss): count what reached the wire vs what was dropped
                stats = world.link_stats[0]
                fraction = stats.tx_dropped / (stats.tx_dropped + stats.tx_sent)
                assert 0.25 < fraction < 0.35, fraction
            finally:
                client.close()

    _run(main(), 60)


def test_cli_prints_ready_lines_and_exits_0_on_sigint_and_sigterm() -> None:
    import signal
    import subprocess
    import sys

    for sig in (signal.SIGINT, signal.SIGTERM):
        plan = _free_plan(2)
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sim_bridge",
                "--count",
                "2",
                "--signing-key",
                "11" * 32,
                "--api-port-base",
                str(plan.api_port_base),
                "--remote-port-base",
                str(plan.remote_port_base),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stdout is not None
            lines = [proc.stdout.readline() for _ in range(2)]  # blocks until printed
            assert lines[1].startswith(
                f"vehicle 2 ready: sysid 2 udp 127.0.0.1:{plan.api_port_base + 1} -> "
                f"127.0.0.1:{plan.remote_port_base + 1} spawn (3.0, 0.0, 0.0)"
            )
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, err
        assert "signing: accepted=0" in out and "Traceback" not in err
