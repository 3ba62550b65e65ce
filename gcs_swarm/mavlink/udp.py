"""A cheap asyncio UDP socket: non-blocking, read in batches from ``loop.add_reader``.

A standard asyncio datagram endpoint costs ~16 us per datagram on the reference machine; reading
with ``recvfrom`` until EAGAIN from one reader callback costs ~2 us. A caller that knows when it
needs the datagrams (a control loop about to tick) can stop the wake-ups (`pause_reading`)
and read what the kernel holds in one go (`read_pending`): one wake-up per tick instead of one
per datagram or two.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Callable, Iterable

Address = tuple[str, int]
DatagramHandler = Callable[[bytes, Address], None]

#: Datagrams read per reader callback before yielding to other ready sockets (fairness).
MAX_BATCH = 256
_RECV_BYTES = 65535


class DatagramSocket:
    """A bound non-blocking UDP socket; ``on_datagram(data, addr)`` runs in the event loop.

    Sends never block: when the kernel buffer is full the datagram is dropped and counted
    (``send_drops``), which is what a lossy radio link does too.
    """

    def __init__(self, sock: socket.socket, on_datagram: DatagramHandler) -> None:
        sock.setblocking(False)
        self._sock = sock
        self._on_datagram = on_datagram
        self._loop: asyncio.AbstractEventLoop | None = None
        self._reading = False
        self.rx_datagrams = 0
        self.tx_datagrams = 0
        self.send_drops = 0

    @classmethod
    def bind(
        cls, host: str, port: int, on_datagram: DatagramHandler, *, reuse: bool = False
    ) -> DatagramSocket:
        """Create a UDP socket bound to host:port (port 0 = ephemeral). OSError if taken."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if reuse:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            sock.bind((host, port))
        except OSError:
            sock.close()
            raise
        return cls(sock, on_datagram)

    @property
    def local_address(self) -> Address:
        """The (host, port) this socket is bound to."""
        host, port = self._sock.getsockname()[:2]
        return host, port

    def start(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        """Start delivering datagrams (must be called from within the event loop)."""
        self._loop = loop or asyncio.get_running_loop()
        self.resume_reading()

    def pause_reading(self) -> None:
        """Stop delivering datagrams as they arrive; they wait in the kernel's buffer (1 MiB
        asked for) until `read_pending` or `resume_reading`."""
        if self._reading and self._loop is not None:
            self._loop.remove_reader(self._sock.fileno())
            self._reading = False

    def resume_reading(self) -> None:
        """Deliver datagrams as they arrive again (after `pause_reading`)."""
        if not self._reading and self._loop is not None:
            self._loop.add_reader(self._sock.fileno(), self._read_ready)
            self._reading = True

    def read_pending(self) -> None:
        """Deliver every datagram the kernel holds now, whether or not reading is paused."""
        if self._loop is not None:
            while self._read_ready():
                pass

    def _read_ready(self) -> bool:
        """Deliver up to MAX_BATCH datagrams; True if the batch filled (more may wait)."""
        recvfrom = self._sock.recvfrom
        handler = self._on_datagram
        received = 0
        try:
            for _ in range(MAX_BATCH):
                try:
                    data, addr = recvfrom(_RECV_BYTES)
                except (BlockingIOError, InterruptedError):
                    return False
                except OSError:
                    # e.g. ECONNREFUSED from an earlier send to a closed port (ICMP): not fatal
                    continue
                received += 1
                handler(data, addr[:2])
        finally:
            self.rx_datagrams += received
        return True

    def sendto(self, data: bytes, addr: Address) -> None:
        """Send one datagram without blocking (dropped and counted if the buffer is full)."""
        try:
            self._sock.sendto(data, addr)
            self.tx_datagrams += 1
        except (BlockingIOError, InterruptedError):
            self.send_drops += 1
        except OSError:
            # nobody listening (ECONNREFUSED) or unreachable: UDP is fire-and-forget
            self.send_drops += 1

    def sendto_many(self, datagrams: Iterable[tuple[bytes, Address]]) -> None:
        """`sendto` for each (data, address), in order (one call for a tick's setpoints)."""
        send = self._sock.sendto
        sent = drops = 0
        for data, addr in datagrams:
            try:
                send(data, addr)
                sent += 1
            except OSError:  # full buffer (BlockingIOError), refused, unreachable: as sendto
                drops += 1
        self.tx_datagrams += sent
        self.send_drops += drops

    def close(self) -> None:
        """Stop reading and close the socket (idempotent)."""
        if self._sock.fileno() >= 0:
            self.pause_reading()
        self._loop = None
        self._sock.close()
