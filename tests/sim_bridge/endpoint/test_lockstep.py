"""``sim-bridge --lockstep`` over real loopback UDP with the real world: the world steps only
within the ground station's grants, and each vehicle's status follows all it sent."""

from __future__ import annotations

import asyncio
import math
import socket
import time

import pytest
from test_endpoint import TIMEOUT_S, _listen, _plan

from gcs_swarm.mavlink import Frame, FrameParser, Packer
from gcs_swarm.mavlink.dialect import mavlink2
from sim_bridge.world import SimBridge, SimConfig

STATUS = mavlink2.MAVLINK_MSG_ID_SIM_LOCKSTEP_STATUS


async def _until_status(sock: socket.socket, parser: FrameParser, grant_us: int,
                        seen: list[Frame]) -> Frame:
    """Read frames (appended to ``seen``) until a status reporting ``grant_us``."""
    loop = asyncio.get_running_loop()
    while True:
        data = await asyncio.wait_for(loop.sock_recv(sock, 65535), TIMEOUT_S)
        for frame in parser.feed_datagram(data):
            seen.append(frame)
            if frame.msg_id == STATUS and frame.msg.grant_usec == grant_us:
                return frame


def _grant(sock: socket.socket, packer: Packer, port: int, sys_id: int, grant_us: int) -> None:
    sock.sendto(packer.pack(mavlink2.MAVLink_sim_lockstep_grant_message(sys_id, 1, grant_us)),
                ("127.0.0.1", port))


@pytest.mark.parametrize("speed", [math.inf, 20.0])
async def test_world_steps_to_the_smallest_grant_and_reports_after_its_telemetry(
        speed: float) -> None:
    plan = _plan()
    listeners = [_listen(plan.remote_port_base + k) for k in (0, 1)]
    parsers = [FrameParser(), FrameParser()]
    gcs = Packer(245, 190)
    config = SimConfig(count=2, speed=speed, ports=plan, lockstep=True)
    try:
        async with SimBridge(config) as sim:
            dt = 1.0 / config.physics_rate_hz
            seen: list[list[Frame]] = [[], []]
            # before any grant: a status at time 0 from each vehicle, and no step taken
            for k in (0, 1):
                first = await _until_status(listeners[k], parsers[k], 0, seen[k])
                assert first.sys_id == k + 1 and first.msg.time_usec == 0
            assert sim.clock.now_s == 0.0
            # vehicle 1 granted 0.5 s, vehicle 2 nothing: the world waits for the smaller
            _grant(listeners[0], gcs, plan.api_port(0), 1, 500_000)
            assert sim.grants is not None
            deadline = time.monotonic() + TIMEOUT_S
            while sim.grants._grant_us[0] != 500_000:  # its datagram is in flight
                assert time.monotonic() < deadline, "grant never received"
                await asyncio.sleep(0)
            assert sim.clock.now_s == 0.0 and sim.grants.grant_us == 0
            # both granted 0.1 s (vehicle 1's larger grant stands, the smallest rules)
            _grant(listeners[1], gcs, plan.api_port(1), 2, 100_000)
            for k in (0, 1):
                status = await _until_status(listeners[k], parsers[k], 100_000, seen[k])
                # stepped as far as a whole 4 ms step fits, never past the grant
                assert 0.1 - dt < status.msg.time_usec * 1e-6 <= 0.1 + 1e-9
                times = [f.msg.time_boot_ms for f in seen[k]
                         if hasattr(f.msg, "time_boot_ms")]  # HEARTBEAT-rate and faster streams
                assert times and max(times) <= 100  # all telemetry came before the status
            assert 0.1 - dt < sim.clock.now_s <= 0.1 + 1e-9
            # a repeated status while waiting: unchanged (a grant lost on the way is recovered)
            again = await _until_status(listeners[0], parsers[0], 100_000, [])
            assert again.msg.time_usec == status.msg.time_usec
            assert sim.clock.now_s == pytest.approx(status.msg.time_usec * 1e-6, abs=1e-9)
    finally:
        for s in listeners:
            s.close()


def test_unpaced_simulator_needs_lockstep() -> None:
    with pytest.raises(ValueError, match="needs --lockstep"):
        SimConfig(count=1, speed=math.inf)


async def test_lockstep_sends_each_vehicles_batch_as_few_datagrams_ending_with_its_status(
) -> None:
    """Lockstep coalesces: a grant's telemetry and the status after it reach the ground
    station in datagrams of several whole packets (at most an Ethernet MTU's payload), the
    status last, so the ground station wakes about once per vehicle per grant."""
    from sim_bridge.endpoint import COALESCE_MAX_BYTES

    plan = _plan()
    sock = _listen(plan.remote_port_base)
    gcs = Packer(245, 190)
    loop = asyncio.get_running_loop()
    config = SimConfig(count=1, speed=math.inf, ports=plan, lockstep=True)
    try:
        async with SimBridge(config):
            await _until_status(sock, FrameParser(), 0, [])
            _grant(sock, gcs, plan.api_port(0), 1, 2_000_000)  # 2 s: 500 steps of telemetry
            parser = FrameParser()
            datagrams: list[list[Frame]] = []
            done = False
            while not done:
                data = await asyncio.wait_for(loop.sock_recv(sock, 65535), TIMEOUT_S)
                assert len(data) <= COALESCE_MAX_BYTES
                datagrams.append(parser.feed_datagram(data))
                done = any(f.msg_id == STATUS and f.msg.grant_usec == 2_000_000
                           for f in datagrams[-1])
            frames = [f for d in datagrams for f in d]
            assert parser.stats.junk_bytes == 0  # whole packets only
            assert len(frames) >= 3 * len(datagrams)  # several packets per datagram
            assert frames[-1].msg_id == STATUS  # the status after everything it covers
    finally:
        sock.close()


async def test_while_its_kernels_load_the_simulator_repeats_its_last_status(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A first run compiles the flight kernels for seconds: meanwhile the simulator keeps the
    ground station hearing its last status (time 0, grant 0), never one for a grant it has
    not stepped to (that would let the ground station tick on telemetry not yet sent)."""
    from sim_bridge.flight import kernels

    load = kernels.warm_up

    def slow_load() -> None:
        time.sleep(1.2)  # stands for a compile; > 2 status repeat periods (0.5 s)
        load()

    monkeypatch.setattr(kernels, "warm_up", slow_load)
    plan = _plan()
    sock = _listen(plan.remote_port_base)
    gcs = Packer(245, 190)
    config = SimConfig(count=1, speed=math.inf, ports=plan, lockstep=True)
    try:
        async with SimBridge(config) as sim:
            parser = FrameParser()
            await _until_status(sock, parser, 0, [])
            _grant(sock, gcs, plan.api_port(0), 1, 100_000)
            seen: list[Frame] = []
            final = await _until_status(sock, parser, 100_000, seen)
            early = [f.msg for f in seen if f.msg_id == STATUS and f is not final]
            assert len(early) >= 2  # repeated while loading
            assert all(m.grant_usec == 0 and m.time_usec == 0 for m in early)
            assert 0.1 - 0.004 < final.msg.time_usec * 1e-6 <= 0.1 + 1e-9
            assert sim.clock.now_s == pytest.approx(final.msg.time_usec * 1e-6, abs=1e-9)
    finally:
        sock.close()
