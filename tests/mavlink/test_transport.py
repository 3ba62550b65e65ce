"""Byte transports over real loopback sockets, a TCP server and a pseudo-terminal; and the
coordinator core on a real socket (what `fly` runs): signing, routing by source address."""

from __future__ import annotations

import asyncio
import os
import pty
import select
import socket
from collections.abc import Callable, Hashable

import pytest

from gcs_swarm.mavlink import FrameParser, Packer, SigningKey
from gcs_swarm.mavlink.transport import (
    TcpTransport,
    TransportError,
    UdpTransport,
    make_transport,
)
from gcs_swarm.mavlink.udp import MAX_BATCH

TIMEOUT_S = 5.0
Received = list[tuple[bytes, Hashable]]


def _heartbeat(packer: Packer) -> bytes:
    return packer.pack(packer.mav.heartbeat_encode(2, 12, 29, 0, 3, 3))


async def _until(cond: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> None:
    async def poll() -> None:
        while not cond():  # noqa: ASYNC110 (a plain predicate; the caller bounds the wait)
            await asyncio.sleep(0.005)

    await asyncio.wait_for(poll(), timeout_s)


def _udp_peer() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    return sock


def _collector() -> tuple[Received, Callable[[bytes, Hashable], None]]:
    got: Received = []
    return got, lambda data, peer: got.append((data, peer))


async def test_udpin_delivers_each_datagram_with_its_source_and_sends_in_order() -> None:
    got, on_bytes = _collector()
    t = make_transport("udpin://127.0.0.1:0", on_bytes)
    assert isinstance(t, UdpTransport) and t.fixed_peer is None and not t.stream
    await t.open()
    peers = {sysid: _udp_peer() for sysid in (1, 2)}
    try:
        for sysid, sock in peers.items():
            sock.sendto(_heartbeat(Packer(sysid, 1)), t.local_address)
        await _until(lambda: len(got) == 2)
        by_sysid = {FrameParser().feed_datagram(d)[0].sys_id: peer for d, peer in got}
        assert by_sysid == {s: sock.getsockname() for s, sock in peers.items()}
        gcs = Packer(245, 190)
        targets = [2, 1, 2]
        raws = gcs.pack_many([gcs.mav.command_long_encode(s, 1, 400, 0, k, 0, 0, 0, 0, 0, 0)
                              for k, s in enumerate(targets)])
        t.send_many((raw, by_sysid[s]) for raw, s in zip(raws, targets, strict=True))
        assert t.tx_packets == 3
        loop = asyncio.get_running_loop()
        seen: dict[int, list[float]] = {1: [], 2: []}
        for sysid, count in ((2, 2), (1, 1)):
            for _ in range(count):
                data = await asyncio.wait_for(loop.sock_recv(peers[sysid], 2048), TIMEOUT_S)
                msg = FrameParser().feed_datagram(data)[0].msg
                assert msg is not None and msg.target_system == sysid
                seen[sysid].append(msg.param1)
        assert seen == {2: [0.0, 2.0], 1: [1.0]}
    finally:
        for sock in peers.values():
            sock.close()
        await t.close()


async def test_held_udp_reads_wait_in_the_kernel_until_read_pending_delivers_all_in_order(
) -> None:
    """What `fly` does before a tick close ahead: datagrams are not delivered as they come
    (no wake-up each) but all at once, in arrival order, more than one reader batch of them;
    released, delivery as they come resumes."""
    got, on_bytes = _collector()
    t = make_transport("udpin://127.0.0.1:0", on_bytes)
    await t.open()
    peer = _udp_peer()
    try:
        t.hold_reads(True)
        packer = Packer(7, 1)
        sent = [packer.pack(packer.mav.system_time_encode(k, k)) for k in range(3 * MAX_BATCH)]
        for raw in sent:
            peer.sendto(raw, t.local_address)
        fd = t._sock._sock.fileno()  # type: ignore[union-attr]
        assert select.select([fd], [], [], TIMEOUT_S)[0]  # the kernel holds them
        for _ in range(3):  # event-loop turns: a live reader would have been called
            await asyncio.sleep(0)
        assert got == []
        t.read_pending()
        assert [d for d, _ in got] == sent
        t.hold_reads(False)
        peer.sendto(sent[0], t.local_address)
        await _until(lambda: len(got) == len(sent) + 1)
    finally:
        peer.close()
        await t.close()


async def test_udpout_sends_to_its_remote_and_hears_replies() -> None:
    vehicle = _udp_peer()
    got, on_bytes = _collector()
    host, port = vehicle.getsockname()
    t = make_transport(f"udpout://{host}:{port}", on_bytes)
    assert t.fixed_peer == (host, port)
    await t.open()
    try:
        t.send_many([(_heartbeat(Packer(245, 190)), t.fixed_peer)])
        loop = asyncio.get_running_loop()
        data, addr = await asyncio.wait_for(loop.sock_recvfrom(vehicle, 2048), TIMEOUT_S)
        assert FrameParser().feed_datagram(data)[0].sys_id == 245
        await loop.sock_sendto(vehicle, _heartbeat(Packer(1, 1)), addr)
        await _until(lambda: len(got) == 1)
        assert got[0][1] == (host, port)
    finally:
        vehicle.close()
        await t.close()


async def test_tcpout_delivers_a_stream_the_parser_reassembles() -> None:
    vehicle = Packer(1, 1)
    got_from_gcs: list[bytes] = []

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        raw = _heartbeat(vehicle)
        writer.write(raw[:7])
        await writer.drain()
        writer.write(raw[7:] + _heartbeat(vehicle))
        await writer.drain()
        got_from_gcs.append(await reader.read(1024))
        writer.close()

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    got, on_bytes = _collector()
    parser = FrameParser()
    frames: list = []
    t = make_transport(f"tcpout://127.0.0.1:{port}",
                       lambda d, p: (on_bytes(d, p), frames.extend(parser.feed(d))))
    assert isinstance(t, TcpTransport) and t.stream
    async with server:
        await t.open()
        try:
            await _until(lambda: len(frames) == 2)
            assert {p for _, p in got} == {None}
            t.send_many([(_heartbeat(Packer(245, 190)), None)])
            await _until(lambda: bool(got_from_gcs))
            assert FrameParser().feed(got_from_gcs[0])[0].sys_id == 245
        finally:
            await t.close()


async def test_tcpout_refused_is_a_transport_error() -> None:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()  # nobody listens there now
    with pytest.raises(TransportError, match="cannot connect"):
        await make_transport(f"tcpout://127.0.0.1:{port}", lambda d, p: None).open()


async def test_serial_transport_over_a_pty() -> None:
    master, slave = pty.openpty()
    device = os.ttyname(slave)
    got, on_bytes = _collector()
    t = make_transport(f"serial://{device}:57600", on_bytes)
    await t.open()
    try:
        os.write(master, _heartbeat(Packer(1, 1)))
        await _until(lambda: len(got) == 1)
        t.send_many([(_heartbeat(Packer(245, 190)), None)])
        loop = asyncio.get_running_loop()
        data = await asyncio.wait_for(loop.run_in_executor(None, os.read, master, 1024),
                                      TIMEOUT_S)
        assert FrameParser().feed(data)[0].sys_id == 245
    finally:
        await t.close()
        os.close(master)
        os.close(slave)


async def test_missing_serial_device_is_a_transport_error() -> None:
    with pytest.raises(TransportError, match="/dev/does-not-exist"):
        await make_transport("serial:///dev/does-not-exist:57600", lambda d, p: None).open()


async def test_signed_coordinator_on_a_real_socket_drops_unsigned_and_learns_no_path() -> None:
    """`fly`'s own adapter (FlyApp: transport + core): a signed coordinator accepts a signed
    vehicle and routes to it by its source address; an unsigned packet teaches nothing."""
    from pathlib import Path

    from gcs_swarm.clocks import MissionClock
    from gcs_swarm.coordinator.session import CoordinatorSession
    from gcs_swarm.fly import FlyApp
    from gcs_swarm.mission.loader import load_mission

    key = SigningKey(b"\x07" * 32)
    mission = load_mission(Path(__file__).parents[2] / "missions/paper/case2-barrier-bounded.yaml")
    session = CoordinatorSession(mission)
    clock = MissionClock(1.0)
    clock.start()
    app = FlyApp(session, ["udpin://127.0.0.1:0"], clock, None, key)
    await app.open()
    unsigned, signed = _udp_peer(), _udp_peer()
    try:
        where = app.transports[0].local_address  # type: ignore[attr-defined]
        unsigned.sendto(_heartbeat(Packer(1, 1)), where)
        signed.sendto(_heartbeat(Packer(2, 1, signing_key=key)), where)
        verifier = app.core.parsers[0].verifier
        assert verifier is not None
        await _until(lambda: verifier.counters.unsigned_rejected == 1
                     and app.core.paths.route(2, clock.now_s()) is not None)
        assert app.core.paths.route(1, clock.now_s()) is None
        assert app.core.paths.route(2, clock.now_s()) == (0, signed.getsockname())
        assert sorted(session.fleet.vehicles) == [2]
    finally:
        unsigned.close()
        signed.close()
        await app.close()


def test_fly_coalesces_each_paths_packets_in_order_within_the_size_limit() -> None:
    """To a lockstep simulator, `fly` joins each path's packets of a tick into datagrams:
    in order per path, whole packets, none past the limit unless one packet alone is."""
    from gcs_swarm.fly import coalesce

    a, b = (0, ("127.0.0.1", 14580)), (1, ("127.0.0.1", 14581))
    packets = [(b"a1" * 10, a), (b"b1" * 10, b), (b"a2" * 10, a), (b"a3" * 10, a),
               (b"big" * 40, b), (b"b2", b)]
    out = coalesce(packets, max_bytes=50)
    per_path = {p: [raw for raw, q in out if q == p] for p in (a, b)}
    assert b"".join(per_path[a]) == b"a1" * 10 + b"a2" * 10 + b"a3" * 10
    assert b"".join(per_path[b]) == b"b1" * 10 + b"big" * 40 + b"b2"
    assert all(len(raw) <= 50 for raw, _ in out if raw != b"big" * 40)
    assert per_path[a] == [b"a1" * 10 + b"a2" * 10, b"a3" * 10]  # the third did not fit
    assert b"big" * 40 in per_path[b]  # a packet longer than the limit goes alone
