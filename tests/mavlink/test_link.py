"""Asyncio links over real loopback sockets, a TCP server and a pseudo-terminal."""

from __future__ import annotations

import asyncio
import os
import pty
import socket
from collections.abc import Callable

import pytest

from gcs_swarm.mavlink import (
    Frame,
    FrameParser,
    LinkError,
    Packer,
    SigningKey,
    TcpLink,
    UdpLink,
    make_link,
)

TIMEOUT_S = 5.0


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


async def test_udpin_answers_each_system_id_at_its_own_address() -> None:
    received: list[Frame] = []
    link = make_link("udpin://127.0.0.1:0", received.append)
    assert isinstance(link, UdpLink)
    async with link:
        port = link.local_address[1]
        peers = {sysid: _udp_peer() for sysid in (1, 2, 3)}
        try:
            for sysid, sock in peers.items():
                sock.sendto(_heartbeat(Packer(sysid, 1)), ("127.0.0.1", port))
            await _until(lambda: len(received) == 3)
            assert sorted(f.sys_id for f in received) == [1, 2, 3]
            gcs = Packer(245, 190)
            for sysid in (3, 1):
                link.send(
                    gcs.pack(gcs.mav.command_long_encode(sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)),
                    sysid,
                )
            loop = asyncio.get_running_loop()
            for sysid in (3, 1):
                data = await asyncio.wait_for(loop.sock_recv(peers[sysid], 2048), TIMEOUT_S)
                msg = FrameParser().feed_datagram(data)[0].msg
                assert msg is not None and msg.target_system == sysid
            with pytest.raises(BlockingIOError):
                peers[2].recv(2048)  # vehicle 2 was not addressed
            link.send(_heartbeat(gcs), to_sys_id=9)
            assert link.unroutable == 1
        finally:
            for sock in peers.values():
                sock.close()


async def test_udpin_send_many_sends_each_packet_to_its_system_ids_address_in_order() -> None:
    received: list[Frame] = []
    link = make_link("udpin://127.0.0.1:0", received.append)
    assert isinstance(link, UdpLink)
    async with link:
        port = link.local_address[1]
        peers = {sysid: _udp_peer() for sysid in (1, 2)}
        try:
            for sysid, sock in peers.items():
                sock.sendto(_heartbeat(Packer(sysid, 1)), ("127.0.0.1", port))
            await _until(lambda: len(received) == 2)
            gcs = Packer(245, 190)
            targets = [2, 1, 7, 2]  # 7 was never heard: unroutable, the rest still sent
            raws = gcs.pack_many([gcs.mav.command_long_encode(t, 1, 400, 0, k, 0, 0, 0, 0, 0, 0)
                                  for k, t in enumerate(targets)])
            link.send_many(raws, targets)
            assert link.unroutable == 1 and link.tx_packets == 3
            loop = asyncio.get_running_loop()
            got: dict[int, list[float]] = {1: [], 2: []}
            for sysid, count in ((2, 2), (1, 1)):
                for _ in range(count):
                    data = await asyncio.wait_for(loop.sock_recv(peers[sysid], 2048), TIMEOUT_S)
                    msg = FrameParser().feed_datagram(data)[0].msg
                    assert msg is not None and msg.target_system == sysid
                    got[sysid].append(msg.param1)
            assert got == {2: [0.0, 3.0], 1: [1.0]}
        finally:
            for sock in peers.values():
                sock.close()


async def test_udpout_sends_to_its_remote_and_hears_replies() -> None:
    vehicle = _udp_peer()
    received: list[Frame] = []
    host, port = vehicle.getsockname()
    try:
        async with make_link(f"udpout://{host}:{port}", received.append) as link:
            gcs = Packer(245, 190)
            link.send(_heartbeat(gcs))
            loop = asyncio.get_running_loop()
            data, addr = await asyncio.wait_for(loop.sock_recvfrom(vehicle, 2048), TIMEOUT_S)
            assert FrameParser().feed_datagram(data)[0].sys_id == 245
            await loop.sock_sendto(vehicle, _heartbeat(Packer(1, 1)), addr)
            await _until(lambda: len(received) == 1)
            assert received[0].sys_id == 1
    finally:
        vehicle.close()


async def test_signed_udp_link_drops_unsigned_packets() -> None:
    key = SigningKey(b"\x07" * 32)
    received: list[Frame] = []
    async with make_link("udpin://127.0.0.1:0", received.append, signing_key=key) as link:
        assert isinstance(link, UdpLink)
        sock = _udp_peer()
        try:
            sock.sendto(_heartbeat(Packer(1, 1)), link.local_address)
            sock.sendto(_heartbeat(Packer(2, 1, signing_key=key)), link.local_address)
            await _until(lambda: len(received) == 1)
            assert received[0].sys_id == 2 and received[0].signed
            assert link.verifier is not None
            await _until(
                lambda: link.verifier is not None and link.verifier.counters.unsigned_rejected == 1
            )
            assert 1 not in link.peers  # a rejected packet teaches no address
        finally:
            sock.close()


async def test_tcpout_round_trip_with_split_writes() -> None:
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
    received: list[Frame] = []
    async with server, make_link(f"tcpout://127.0.0.1:{port}", received.append) as link:
        assert isinstance(link, TcpLink)
        await _until(lambda: len(received) == 2)
        link.send(_heartbeat(Packer(245, 190)))
        await _until(lambda: bool(got_from_gcs))
        assert FrameParser().feed(got_from_gcs[0])[0].sys_id == 245


async def test_tcpout_refused_is_a_link_error() -> None:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()  # nobody listens there now
    with pytest.raises(LinkError, match="cannot connect"):
        await make_link(f"tcpout://127.0.0.1:{port}", lambda f: None).open()


async def test_serial_link_over_a_pty() -> None:
    master, slave = pty.openpty()
    device = os.ttyname(slave)
    received: list[Frame] = []
    try:
        async with make_link(f"serial://{device}:57600", received.append) as link:
            os.write(master, _heartbeat(Packer(1, 1)))
            await _until(lambda: len(received) == 1)
            link.send(_heartbeat(Packer(245, 190)))
            loop = asyncio.get_running_loop()
            fut = loop.run_in_executor(None, os.read, master, 1024)
            data = await asyncio.wait_for(fut, TIMEOUT_S)
            assert FrameParser().feed(data)[0].sys_id == 245
    finally:
        os.close(master)
        os.close(slave)


async def test_missing_serial_device_is_a_link_error() -> None:
    with pytest.raises(LinkError, match="/dev/does-not-exist"):
        await make_link("serial:///dev/does-not-exist:57600", lambda f: None).open()
