"""Byte transports from connection URLs: sockets and devices, nothing MAVLink (asyncio).

A transport delivers what arrives as ``on_bytes(data, peer)`` (a datagram with its source
address, or a stream chunk with None) and sends bytes to a peer; framing, parsing, signing and
routing live in the sans-IO core that uses it (`gcs_swarm.coordinator.core`). Nothing here
blocks: sends are fire-and-forget with bounded buffers (a full buffer drops and counts, as a
lossy radio does), and connecting is bounded by ``connect_timeout_s``.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
from collections.abc import Callable, Hashable, Iterable

from .serial_port import open_serial
from .udp import Address, DatagramSocket
from .url import Endpoint, parse_url

BytesHandler = Callable[[bytes, Hashable], None]
#: bytes a stream transport may hold unsent before it drops packets (a stalled peer must not
#: grow memory without bound)
STREAM_BUFFER_LIMIT_BYTES = 1 << 20


class TransportError(ConnectionError):
    """A transport could not be opened (port taken, host unreachable, device missing)."""


class Transport:
    """Base: ``stream`` (bytes arrive as a stream, not datagrams), ``fixed_peer`` (where to
    send before anything is heard: a ``udpout`` remote; None for stream transports, whose
    peer is the line itself), counters."""

    stream = False

    def __init__(self, endpoint: Endpoint, on_bytes: BytesHandler) -> None:
        self.endpoint = endpoint
        self._on_bytes = on_bytes
        self.tx_packets = 0
        self.tx_drops = 0

    @property
    def fixed_peer(self) -> Hashable | None:
        """The peer that exists before anything is heard (None: none, or a stream)."""
        return None

    async def open(self) -> None:
        """Bind, connect or open the device; TransportError on failure."""
        raise NotImplementedError

    def send_many(self, packets: Iterable[tuple[bytes, Hashable]]) -> None:
        """Send each (bytes, peer) in order (``peer``: an address, or None on a stream)."""
        raise NotImplementedError

    def hold_reads(self, hold: bool) -> None:
        """``hold``: stop delivering bytes as they arrive, until `read_pending` (a caller
        about to tick reads a tick's telemetry in one go); False: deliver as they arrive.
        Transports that cannot hold (streams, devices) keep delivering."""

    def read_pending(self) -> None:
        """Deliver whatever has arrived and is held (nothing for transports that cannot
        hold)."""

    async def close(self) -> None:
        """Close (idempotent)."""
        raise NotImplementedError


class UdpTransport(Transport):
    """``udpin://HOST:PORT`` (bind it; answer each peer at its own address) or
    ``udpout://HOST:PORT`` (bind an ephemeral port; the remote is the fixed peer)."""

    def __init__(self, endpoint: Endpoint, on_bytes: BytesHandler) -> None:
        super().__init__(endpoint, on_bytes)
        self._sock: DatagramSocket | None = None

    @property
    def fixed_peer(self) -> Hashable | None:
        e = self.endpoint
        return (e.host, e.port) if e.scheme == "udpout" else None

    async def open(self) -> None:
        e = self.endpoint
        host, port = (e.host, e.port) if e.scheme == "udpin" else ("0.0.0.0", 0)
        try:
            self._sock = DatagramSocket.bind(host, port, self._on_bytes)
        except OSError as exc:
            raise TransportError(f"{e.url}: cannot bind {host}:{port}: {exc}") from exc
        self._sock.start()

    @property
    def local_address(self) -> Address:
        """Where this transport listens."""
        assert self._sock is not None, "transport not open"
        return self._sock.local_address

    @property
    def rx_datagrams(self) -> int:
        """Datagrams received."""
        return 0 if self._sock is None else self._sock.rx_datagrams

    def send_many(self, packets: Iterable[tuple[bytes, Hashable]]) -> None:
        sock = self._sock
        batch = list(packets)
        if sock is None:
            self.tx_drops += len(batch)
            return
        before = sock.send_drops
        # a datagram transport's peers are addresses
        sock.sendto_many(batch)  # type: ignore[arg-type]
        drops = sock.send_drops - before
        self.tx_drops += drops
        self.tx_packets += len(batch) - drops

    def hold_reads(self, hold: bool) -> None:
        if self._sock is not None:
            if hold:
                self._sock.pause_reading()
            else:
                self._sock.resume_reading()

    def read_pending(self) -> None:
        if self._sock is not None:
            self._sock.read_pending()

    async def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class TcpTransport(Transport):
    """``tcpout://HOST:PORT``: a TCP client (a simulator, mavlink-router)."""

    stream = True

    def __init__(self, endpoint: Endpoint, on_bytes: BytesHandler, *,
                 connect_timeout_s: float = 5.0) -> None:
        super().__init__(endpoint, on_bytes)
        self._connect_timeout_s = connect_timeout_s
        self._writer: asyncio.StreamWriter | None = None
        self._reader_task: asyncio.Task[None] | None = None

    async def open(self) -> None:
        e = self.endpoint
        try:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection(e.host, e.port), self._connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise TransportError(f"{e.url}: cannot connect: {exc or 'timed out'}") from exc
        sock = writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._writer = writer
        self._reader_task = asyncio.create_task(self._read(reader), name=e.url)

    async def _read(self, reader: asyncio.StreamReader) -> None:
        while data := await reader.read(65536):
            self._on_bytes(data, None)

    def send_many(self, packets: Iterable[tuple[bytes, Hashable]]) -> None:
        writer = self._writer
        for raw, _ in packets:
            if (writer is None or writer.is_closing()
                    or writer.transport.get_write_buffer_size() > STREAM_BUFFER_LIMIT_BYTES):
                self.tx_drops += 1
                continue
            writer.write(raw)
            self.tx_packets += 1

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


class SerialTransport(Transport):
    """``serial:///dev/ttyX:BAUD``: a POSIX serial device in raw mode (termios)."""

    stream = True

    def __init__(self, endpoint: Endpoint, on_bytes: BytesHandler) -> None:
        super().__init__(endpoint, on_bytes)
        self._fd: int | None = None
        self._pending = bytearray()
        self._loop: asyncio.AbstractEventLoop | None = None

    async def open(self) -> None:
        try:
            self._fd = open_serial(self.endpoint.device, self.endpoint.baud)
        except OSError as exc:
            raise TransportError(f"{self.endpoint.url}: {exc}") from exc
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self._fd, self._read_ready)

    def _read_ready(self) -> None:
        assert self._fd is not None
        try:
            data = os.read(self._fd, 65536)
        except (BlockingIOError, InterruptedError):
            return
        if data:
            self._on_bytes(data, None)

    def send_many(self, packets: Iterable[tuple[bytes, Hashable]]) -> None:
        for raw, _ in packets:
            if self._fd is None or len(self._pending) > STREAM_BUFFER_LIMIT_BYTES:
                self.tx_drops += 1
                continue
            self._pending += raw
            self.tx_packets += 1
        if self._fd is not None and self._pending:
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


def make_transport(url: str | Endpoint, on_bytes: BytesHandler, *,
                   connect_timeout_s: float = 5.0) -> Transport:
    """The transport for a URL (not yet open). ValueError for a malformed URL."""
    endpoint = parse_url(url) if isinstance(url, str) else url
    if endpoint.scheme in ("udpin", "udpout"):
        return UdpTransport(endpoint, on_bytes)
    if endpoint.scheme == "tcpout":
        return TcpTransport(endpoint, on_bytes, connect_timeout_s=connect_timeout_s)
    return SerialTransport(endpoint, on_bytes)
