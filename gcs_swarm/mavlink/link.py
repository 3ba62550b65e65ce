"""Asyncio MAVLink links from connection URLs (udpin, udpout, tcpout, serial).

A link moves bytes and frames; it knows nothing about vehicles beyond the source address each
system id was last heard from (so one shared UDP port answers every vehicle at its own
address). Every packet in and out can be recorded to a tlog. Nothing here blocks: sends are
fire-and-forget with bounded buffers, and connecting is bounded by ``connect_timeout_s``.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
from collections.abc import Callable, Collection, Sequence
from types import TracebackType

from .codec import Frame, FrameParser
from .serial_port import open_serial
from .signing import SignatureVerifier, SigningKey
from .tlog import TlogWriter
from .udp import Address, DatagramSocket
from .url import Endpoint, parse_url

FrameHandler = Callable[[Frame], None]
#: Bytes a stream link may hold unsent before it drops packets (a stalled peer must not grow
#: memory without bound).
STREAM_BUFFER_LIMIT_BYTES = 1 << 20


class LinkError(ConnectionError):
    """A link could not be opened (port taken, host unreachable, device missing)."""


class Link:
    """Base for all links: parsing, signing checks, tlog and counters.

    ``on_frame`` is called in the event loop for every accepted frame (decoded if its id is in
    ``wanted_ids``, or always when ``wanted_ids`` is None).
    """

    def __init__(
        self,
        endpoint: Endpoint,
        on_frame: FrameHandler,
        *,
        wanted_ids: Collection[int] | None = None,
        signing_key: SigningKey | None = None,
        tlog: TlogWriter | None = None,
    ) -> None:
        self.endpoint = endpoint
        self._on_frame = on_frame
        verifier = SignatureVerifier(signing_key) if signing_key is not None else None
        self.parser = FrameParser(wanted_ids=wanted_ids, verifier=verifier)
        self.tlog = tlog
        self.tx_packets = 0
        self.tx_drops = 0

    @property
    def verifier(self) -> SignatureVerifier | None:
        """The incoming-signature verifier (None when signing is off)."""
        return self.parser.verifier

    async def open(self) -> None:
        """Open the link (bind, connect or open the device). LinkError on failure."""
        raise NotImplementedError

    async def close(self) -> None:
        """Close the link (idempotent)."""
        raise NotImplementedError

    def send(self, raw: bytes, to_sys_id: int | None = None) -> None:
        """Send one packed packet, to the address of ``to_sys_id`` where that matters."""
        raise NotImplementedError

    def send_many(self, raws: Sequence[bytes], to_sys_ids: Sequence[int | None]) -> None:
        """``send(raws[k], to_sys_ids[k])`` for every k, in order."""
        for raw, sys_id in zip(raws, to_sys_ids, strict=True):
            self.send(raw, sys_id)

    def _deliver(self, frames: list[Frame]) -> None:
        tlog = self.tlog
        for frame in frames:
            if tlog is not None:
                tlog.write(frame.raw)
            self._on_frame(frame)

    def _record_tx(self, raw: bytes) -> None:
        self.tx_packets += 1
        if self.tlog is not None:
            self.tlog.write(raw)

    async def __aenter__(self) -> Link:
        await self.open()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()


class UdpLink(Link):
    """``udpin://`` (bind HOST:PORT, answer each system id at its source address) or
    ``udpout://`` (bind an ephemeral port, send everything to HOST:PORT)."""

    def __init__(
        self,
        endpoint: Endpoint,
        on_frame: FrameHandler,
        **kwargs: object,
    ) -> None:
        super().__init__(endpoint, on_frame, **kwargs)  # type: ignore[arg-type]
        self._sock: DatagramSocket | None = None
        #: system id -> source address it was last heard from
        self.peers: dict[int, Address] = {}
        self.unroutable = 0

    async def open(self) -> None:
        host, port = (
            (self.endpoint.host, self.endpoint.port)
            if self.endpoint.scheme == "udpin"
            else ("0.0.0.0", 0)
        )
        try:
            self._sock = DatagramSocket.bind(host, port, self._datagram)
        except OSError as exc:
            raise LinkError(f"{self.endpoint.url}: cannot bind {host}:{port}: {exc}") from exc
        self._sock.start()

    @property
    def local_address(self) -> Address:
        """Where this link listens."""
        assert self._sock is not None, "link not open"
        return self._sock.local_address

    def _datagram(self, data: bytes, addr: Address) -> None:
        frames = self.parser.feed_datagram(data)
        for frame in frames:
            self.peers[frame.sys_id] = addr
        self._deliver(frames)

    def send(self, raw: bytes, to_sys_id: int | None = None) -> None:
        sock = self._sock
        if sock is None:
            self.tx_drops += 1
            return
        if self.endpoint.scheme == "udpout":
            sock.sendto(raw, (self.endpoint.host, self.endpoint.port))
        elif to_sys_id is not None and to_sys_id != 0:
            addr = self.peers.get(to_sys_id)
            if addr is None:
                self.unroutable += 1
                return
            sock.sendto(raw, addr)
        else:
            if not self.peers:
                self.unroutable += 1
                return
            for addr in set(self.peers.values()):
                sock.sendto(raw, addr)
        self._record_tx(raw)

    def send_many(self, raws: Sequence[bytes], to_sys_ids: Sequence[int | None]) -> None:
        sock = self._sock
        if sock is None or self.endpoint.scheme != "udpin" or not all(to_sys_ids):
            super().send_many(raws, to_sys_ids)
            return
        # udpin to known system ids (a tick's setpoints): each to its vehicle's address
        peers, tlog = self.peers, self.tlog
        out: list[tuple[bytes, Address]] = []
        for raw, sys_id in zip(raws, to_sys_ids, strict=True):
            addr = peers.get(sys_id)  # type: ignore[arg-type]
            if addr is None:
                self.unroutable += 1
                continue
            out.append((raw, addr))
            if tlog is not None:
                tlog.write(raw)
        sock.sendto_many(out)
        self.tx_packets += len(out)

    async def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class _StreamLink(Link):
    """Common part of byte-stream links (TCP, serial): one parser, one peer."""

    def _bytes(self, data: bytes) -> None:
        self._deliver(self.parser.feed(data))


class TcpLink(_StreamLink):
    """``tcpout://HOST:PORT``: a TCP client (e.g. to a simulator or mavlink-router)."""

    def __init__(
        self,
        endpoint: Endpoint,
        on_frame: FrameHandler,
        *,
        connect_timeout_s: float = 5.0,
        **kwargs: object,
    ) -> None:
        super().__init__(endpoint, on_frame, **kwargs)  # type: ignore[arg-type]
        self._connect_timeout_s = connect_timeout_s
        self._writer: asyncio.StreamWriter | None = None
        self._reader_task: asyncio.Task[None] | None = None

    async def open(self) -> None:
        try:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection(self.endpoint.host, self.endpoint.port),
                self._connect_timeout_s,
            )
        except (OSError, TimeoutError) as exc:
            raise LinkError(f"{self.endpoint.url}: cannot connect: {exc or 'timed out'}") from exc
        sock = writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._writer = writer
        self._reader_task = asyncio.create_task(self._read(reader), name=f"{self.endpoint.url}")

    async def _read(self, reader: asyncio.StreamReader) -> None:
        while True:
            data = await reader.read(65536)
            if not data:
                return
            self._bytes(data)

    def send(self, raw: bytes, to_sys_id: int | None = None) -> None:
        writer = self._writer
        if writer is None or writer.is_closing():
            self.tx_drops += 1
            return
        if writer.transport.get_write_buffer_size() > STREAM_BUFFER_LIMIT_BYTES:
            self.tx_drops += 1
            return
        writer.write(raw)
        self._record_tx(raw)

    @property
    def connected(self) -> bool:
        """False once the peer closed the connection."""
        return self._reader_task is not None and not self._reader_task.done()

    async def close(self) -> None:
        if self._reader_task is not None:
            self._reader_task.cancel()
            await asyncio.gather(self._reader_task, return_exceptions=True)
            self._reader_task = None
        if self._writer is not None:
            self._writer.close()
            with contextlib.suppress(OSError, TimeoutError):
                await asyncio.wait_for(self._writer.wait_closed(), 1.0)
            self._writer = None


class SerialLink(_StreamLink):
    """``serial:///dev/ttyX:BAUD``: a POSIX serial device in raw mode (termios, no pyserial)."""

    def __init__(self, endpoint: Endpoint, on_frame: FrameHandler, **kwargs: object) -> None:
        super().__init__(endpoint, on_frame, **kwargs)  # type: ignore[arg-type]
        self._fd: int | None = None
        self._pending = bytearray()
        self._loop: asyncio.AbstractEventLoop | None = None

    async def open(self) -> None:
        try:
            self._fd = open_serial(self.endpoint.device, self.endpoint.baud)
        except OSError as exc:
            raise LinkError(f"{self.endpoint.url}: {exc}") from exc
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self._fd, self._read_ready)

    def _read_ready(self) -> None:
        assert self._fd is not None
        try:
            data = os.read(self._fd, 65536)
        except (BlockingIOError, InterruptedError):
            return
        if data:
            self._bytes(data)

    def send(self, raw: bytes, to_sys_id: int | None = None) -> None:
        if self._fd is None or len(self._pending) > STREAM_BUFFER_LIMIT_BYTES:
            self.tx_drops += 1
            return
        self._pending += raw
        self._record_tx(raw)
        self._flush()

    def _flush(self) -> None:
        assert self._fd is not None and self._loop is not None
        try:
            written = os.write(self._fd, self._pending)
        except (BlockingIOError, InterruptedError):
            written = 0
        del self._pending[:written]
        if self._pending:
            self._loop.add_writer(self._fd, self._writable)

    def _writable(self) -> None:
        assert self._fd is not None and self._loop is not None
        self._loop.remove_writer(self._fd)
        self._flush()

    async def close(self) -> None:
        if self._fd is not None and self._loop is not None:
            self._loop.remove_reader(self._fd)
            self._loop.remove_writer(self._fd)
            os.close(self._fd)
        self._fd = None


def make_link(
    url: str | Endpoint,
    on_frame: FrameHandler,
    *,
    wanted_ids: Collection[int] | None = None,
    signing_key: SigningKey | None = None,
    tlog: TlogWriter | None = None,
    connect_timeout_s: float = 5.0,
) -> Link:
    """A link for a URL (not yet open: ``async with make_link(...) as link``).

    ValueError for a malformed URL (see ``parse_url``).
    """
    endpoint = parse_url(url) if isinstance(url, str) else url
    common: dict[str, object] = {
        "wanted_ids": wanted_ids,
        "signing_key": signing_key,
        "tlog": tlog,
    }
    if endpoint.scheme in ("udpin", "udpout"):
        return UdpLink(endpoint, on_frame, **common)
    if endpoint.scheme == "tcpout":
        return TcpLink(endpoint, on_frame, connect_timeout_s=connect_timeout_s, **common)
    return SerialLink(endpoint, on_frame, **common)
