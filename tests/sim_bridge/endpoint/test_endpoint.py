"""Real loopback UDP: PX4 SITL addressing, signing on the endpoint, SimBridge pacing (fakes)."""

from __future__ import annotations

import asyncio
import socket
import time

import pytest
from conftest import free_port_base
from endpoint_fakes import FakeAutopilot, fake_world

from gcs_swarm.mavlink import Frame, FrameParser, Packer, SigningKey
from sim_bridge.endpoint import PortPlan
from sim_bridge.world import SimBridge, SimConfig

TIMEOUT_S = 5.0


def _plan() -> PortPlan:
    base = free_port_base(40)
    return PortPlan(
        api_port_base=base,
        remote_port_base=base + 20,
        mirror_port_base=base + 30,
        mirror_remote_port=base + 39,
    )


def _listen(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.setblocking(False)
    return sock


async def _recv_frames(sock: socket.socket, want: int, parser: FrameParser) -> list[Frame]:
    loop = asyncio.get_running_loop()
    frames: list[Frame] = []
    while len(frames) < want:
        data = await asyncio.wait_for(loop.sock_recv(sock, 4096), TIMEOUT_S)
        frames += parser.feed_datagram(data)
    return frames


async def test_vehicles_stream_unasked_to_px4_ports_and_answer_the_last_sender() -> None:
    plan = _plan()
    # vehicles 0 and 1 stream to their own port; vehicles 10 and 11 share remote_base + 9
    listeners = {k: _listen(plan.remote_port_base + k) for k in (0, 1, 9)}
    config = SimConfig(count=12, speed=5.0, ports=plan)
    try:
        async with SimBridge(config, world_factory=fake_world) as sim:
            assert sim.ready_lines()[0] == (
                f"vehicle 1 ready: sysid 1 udp 127.0.0.1:{plan.api_port_base} -> "
                f"127.0.0.1:{plan.remote_port_base} spawn (0.0, 0.0, 0.0)"
            )
            first = await _recv_frames(listeners[0], 1, FrameParser())
            assert {f.sys_id for f in first} == {1}
            assert {f.sys_id for f in await _recv_frames(listeners[1], 1, FrameParser())} == {2}
            shared = await _recv_frames(listeners[9], 12, FrameParser())
            assert {f.sys_id for f in shared} >= {10, 11, 12}
            # a client on some other port talks to vehicle 3 and is answered there
            client = _listen(0)
            try:
                gcs = Packer(245, 190)
                arm = gcs.mav.command_long_encode(3, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                client.sendto(gcs.pack(arm), ("127.0.0.1", plan.api_port_base + 2))
                parser = FrameParser()
                got: list[Frame] = []
                while not any(f.msg_id == 77 for f in got):
                    got += await _recv_frames(client, 1, parser)
                assert {f.sys_id for f in got} == {3}
                ap = sim.world.autopilots[2]  # type: ignore[union-attr]
                assert isinstance(ap, FakeAutopilot) and ap.armed
                await sim.wait_until(lambda: sim.state.pos_enu_m[2, 2] > 0.5, TIMEOUT_S)
                assert sim.state.pos_enu_m[1, 2] == 0.0
            finally:
                client.close()
    finally:
        for sock in listeners.values():
            sock.close()


async def test_port_in_use_is_an_oserror_and_nothing_stays_bound() -> None:
    plan = _plan()
    blocker = _listen(plan.api_port_base + 1)
    try:
        with pytest.raises(OSError):
            async with SimBridge(SimConfig(count=2, ports=plan), world_factory=fake_world):
                pass
        _listen(plan.api_port_base).close()  # vehicle 0's port was released
    finally:
        blocker.close()


async def test_gcs_mirror_streams_to_its_port_and_accepts_commands() -> None:
    plan = _plan()
    qgc = _listen(plan.mirror_remote_port)
    try:
        async with SimBridge(
            SimConfig(count=2, gcs_mirror=True, ports=plan), world_factory=fake_world
        ) as sim:
            frames = await _recv_frames(qgc, 2, FrameParser())
            assert {f.sys_id for f in frames} == {1, 2}
            gcs = Packer(255, 190)
            arm = gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            qgc.sendto(gcs.pack(arm), ("127.0.0.1", plan.mirror_port_base))
            await sim.wait_until(lambda: sim.world.autopilots[0].armed, TIMEOUT_S)  # type: ignore[union-attr]
    finally:
        qgc.close()


async def test_signed_endpoint_rejects_unsigned_bad_and_replayed_packets() -> None:
    plan = _plan()
    key = SigningKey(bytes(range(32)))
    config = SimConfig(count=1, signing_key=key, ports=plan)
    remote = _listen(plan.remote_port_base)
    try:
        async with SimBridge(config, world_factory=fake_world) as sim:
            frames = await _recv_frames(remote, 1, FrameParser())
            assert frames[0].signed  # the vehicle signs what it sends
            ap = sim.world.autopilots[0]  # type: ignore[union-attr]
            assert isinstance(ap, FakeAutopilot)
            dest = ("127.0.0.1", plan.api_port_base)

            def arm(packer: Packer) -> bytes:
                return packer.pack(
                    packer.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                )

            good = arm(Packer(245, 190, signing_key=key))
            for raw in (
                arm(Packer(245, 190)),
                arm(Packer(245, 190, signing_key=SigningKey(b"x" * 32))),
            ):
                remote.sendto(raw, dest)
            counters = sim.endpoints[0].signing_counters
            assert counters is not None
            await sim.wait_until(
                lambda: counters.unsigned_rejected + counters.badsig_rejected == 2, TIMEOUT_S
            )
            assert not ap.armed and ap.received == []
            remote.sendto(good, dest)
            await sim.wait_until(lambda: ap.armed, TIMEOUT_S)
            ap.armed = False
            remote.sendto(good, dest)  # replayed
            await sim.wait_until(lambda: counters.replay_rejected == 1, TIMEOUT_S)
            assert not ap.armed and len(ap.received) == 1
            assert sim.signing_summary() == {
                "accepted": 1,
                "unsigned_accepted": 0,
                "unsigned_rejected": 1,
                "badsig_rejected": 1,
                "replay_rejected": 1,
            }
    finally:
        remote.close()


async def test_speed_scales_sim_time_against_wall_time() -> None:
    async with SimBridge(
        SimConfig(count=2, speed=20.0, ports=_plan()), world_factory=fake_world
    ) as sim:
        t0 = time.monotonic()
        await sim.wait_sim_time(4.0, 10.0)
        wall = time.monotonic() - t0
        assert 0.15 < wall < 0.6  # 4 s of sim at 20x = 0.2 s wall (loose for a busy machine)
        world = sim.world
        assert world is not None
        # sim time is advanced by physics steps only
        assert sim.clock.now_s == pytest.approx(world.steps * world.dt_s, abs=1e-9)


async def test_signed_simulator_rejects_10000_hostile_frames_of_each_kind() -> None:
    """The simulator's side of the signing attacks (the coordinator's: tests/coordinator/
    test_signing_attacks.py): unsigned, wrong-key, forged far-future timestamps, replays on
    the same link and on the vehicle's other link (the GCS mirror: one replay state per
    vehicle), and a stream more than a minute old are all rejected and counted; the real
    ground station's commands are each accepted once among them."""
    plan = _plan()
    key = SigningKey(bytes(range(32)))
    n = 10_000
    config = SimConfig(count=1, signing_key=key, ports=plan, gcs_mirror=True)
    attacker = _listen(plan.remote_port_base + 5)
    try:
        async with SimBridge(config, world_factory=fake_world) as sim:
            ap = sim.world.autopilots[0]  # type: ignore[union-attr]
            assert isinstance(ap, FakeAutopilot)
            counters = sim.endpoints[0].signing_counters
            assert counters is not None
            api = ("127.0.0.1", plan.api_port_base)
            mirror = ("127.0.0.1", plan.mirror_port_base)
            gcs = Packer(245, 190, signing_key=key)

            def ping(packer: Packer, k: int) -> bytes:  # COMMAND_LONG 512 asks; answered
                return packer.pack(packer.mav.command_long_encode(
                    1, 1, 512, 0, float(k), 0, 0, 0, 0, 0, 0))

            captured = [ping(gcs, k) for k in range(50)]
            for raw in captured:
                attacker.sendto(raw, api)
            await sim.wait_until(lambda: counters.accepted == 50, TIMEOUT_S)

            def forged(raw: bytes) -> bytes:
                trailer = len(raw) - 13
                ts = int.from_bytes(raw[trailer + 1: trailer + 7], "little") + 10 ** 14
                return raw[: trailer + 1] + ts.to_bytes(6, "little") + raw[trailer + 7:]

            unsigned = Packer(245, 190)
            wrong = Packer(245, 190, signing_key=SigningKey(b"x" * 32))
            stale = Packer(246, 190, signing_key=key, now_unix_s=time.time() - 120.0)
            kinds = [
                (lambda k: ping(unsigned, k), api),
                (lambda k: ping(wrong, k), api),
                (lambda k: forged(captured[k % 50]), api),
                (lambda k: captured[k % 50], api),
                (lambda k: captured[k % 50], mirror),
                (lambda k: ping(stale, k), api),
            ]
            def rejected() -> int:
                return (counters.unsigned_rejected + counters.badsig_rejected
                        + counters.replay_rejected)

            legit = 50
            sent = 0
            for make, dest in kinds:
                for k in range(n):
                    attacker.sendto(make(k), dest)
                    sent += 1
                    if k % 500 == 499:  # paced: the kernel's buffer never overflows
                        attacker.sendto(ping(gcs, 1000 + legit), api)
                        legit += 1
                        await sim.wait_until(
                            lambda s=sent, g=legit: rejected() == s and counters.accepted == g,
                            TIMEOUT_S)
            assert counters.unsigned_rejected == n
            assert counters.badsig_rejected == 2 * n
            assert counters.replay_rejected == 3 * n
            # only the real ground station's commands reached the autopilot, each once
            assert [t for t, _ in ap.received].count("COMMAND_LONG") == legit
    finally:
        attacker.close()
