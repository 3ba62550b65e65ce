"""The UDP endpoints of one simulated vehicle, addressed exactly as PX4 SITL does.

Instance i binds ``host:(api_port_base + i)`` (14580+i) and streams from boot, unasked, to
``host:(remote_port_base + min(i, 9))`` (14540+i, 14549 from the eleventh vehicle on). Once a
peer sends to it, it also answers that peer's source address (the last sender), as PX4's
``init_udp`` does, so a client on any port can talk to it. With the GCS mirror on, a second
socket bound to 18570+i sends everything to 14550 too and accepts commands from there.
Signing: when a key is set, both sockets verify incoming packets with one verifier (one replay
state per vehicle) and drop what fails.

``coalesce``: packets are held and sent by ``flush`` as few datagrams as they fit in (up to
COALESCE_MAX_BYTES each, whole packets only; MAVLink over UDP allows several packets per
datagram and every receiver parses them in order). A lockstep simulator flushes after each
batch of steps and after its status, so the ground station wakes once per vehicle per grant
instead of once per message; free-running, each packet is its own datagram, as PX4 sends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from gcs_swarm.mavlink import (
    DatagramSocket,
    Frame,
    FrameParser,
    SignatureVerifier,
    SigningCounters,
    SigningKey,
)
from gcs_swarm.mavlink.udp import Address

FramesHandler = Callable[[int, list[Frame]], None]

#: Largest coalesced datagram, bytes: fits a 1500-byte Ethernet MTU with IP and UDP headers
#: (an external ``sim-bridge --lockstep`` may be reached over a network, not only loopback).
COALESCE_MAX_BYTES = 1472


@dataclass(frozen=True)
class PortPlan:
    """Port numbering of the simulator's vehicles (defaults: PX4 SITL's)."""

    host: str = "127.0.0.1"
    api_port_base: int = 14580
    remote_port_base: int = 14540
    mirror_port_base: int = 18570
    mirror_remote_port: int = 14550

    def api_port(self, instance: int) -> int:
        """Port vehicle ``instance`` binds for the API/offboard link."""
        return self.api_port_base + instance

    def remote_port(self, instance: int) -> int:
        """Port vehicle ``instance`` streams to from boot (PX4: 14540+i, 14549 for i > 9)."""
        return self.remote_port_base + min(instance, 9)


class _Channel:
    """One socket of a vehicle: a default remote plus the last sender's address."""

    def __init__(
        self,
        sock: DatagramSocket,
        remote: Address,
        parser: FrameParser,
    ) -> None:
        self.sock = sock
        self.remote = remote
        self.parser = parser
        self.last_sender: Address | None = None
        self._held: list[bytes] = []
        self._held_bytes = 0

    def send(self, raw: bytes) -> None:
        self.sock.sendto(raw, self.remote)
        last = self.last_sender
        if last is not None and last != self.remote:
            self.sock.sendto(raw, last)

    def hold(self, raw: bytes) -> None:
        """Keep a packet for the next ``flush`` (a full datagram's worth goes out now)."""
        if self._held_bytes + len(raw) > COALESCE_MAX_BYTES and self._held:
            self.flush()
        self._held.append(raw)
        self._held_bytes += len(raw)

    def flush(self) -> None:
        """Send the held packets as one datagram."""
        if not self._held:
            return
        held = self._held
        self._held = []
        self._held_bytes = 0
        self.send(held[0] if len(held) == 1 else b"".join(held))


class VehicleEndpoint:
    """UDP endpoint(s) of vehicle ``instance``; received frames go to ``on_frames(i, frames)``.

    OSError from the constructor if a port is taken (another simulator or PX4 running).
    """

    def __init__(
        self,
        instance: int,
        on_frames: FramesHandler,
        *,
        ports: PortPlan | None = None,
        signing_key: SigningKey | None = None,
        gcs_mirror: bool = False,
        coalesce: bool = False,
    ) -> None:
        self.instance = instance
        self.coalesce = coalesce
        self.ports = ports or PortPlan()
        self._on_frames = on_frames
        self.verifier = SignatureVerifier(signing_key) if signing_key is not None else None
        p = self.ports
        self._channels: list[_Channel] = []
        try:
            self._add_channel(p.api_port(instance), p.remote_port(instance))
            if gcs_mirror:
                self._add_channel(p.mirror_port_base + instance, p.mirror_remote_port)
        except OSError:
            self.close()
            raise

    def _add_channel(self, bind_port: int, remote_port: int) -> None:
        channel: _Channel | None = None

        def on_datagram(data: bytes, addr: Address) -> None:
            assert channel is not None
            frames = channel.parser.feed_datagram(data)
            if frames:
                channel.last_sender = addr
                self._on_frames(self.instance, frames)

        sock = DatagramSocket.bind(self.ports.host, bind_port, on_datagram)
        parser = FrameParser(verifier=self.verifier)
        channel = _Channel(sock, (self.ports.host, remote_port), parser)
        self._channels.append(channel)

    def start(self) -> None:
        """Start receiving (inside the running event loop)."""
        for channel in self._channels:
            channel.sock.start()

    @property
    def api_address(self) -> Address:
        """(host, port) of the API link socket."""
        return self._channels[0].sock.local_address

    @property
    def api_remote(self) -> Address:
        """Where the API link streams from boot."""
        return self._channels[0].remote

    def send(self, raw: bytes) -> None:
        """Send one packet on every channel (default remote and last sender); with
        ``coalesce``, at the next ``flush``."""
        if self.coalesce:
            for channel in self._channels:
                channel.hold(raw)
            return
        for channel in self._channels:
            channel.send(raw)

    def flush(self) -> None:
        """Send what ``coalesce`` held, in order (nothing to do without it)."""
        for channel in self._channels:
            channel.flush()

    @property
    def signing_counters(self) -> SigningCounters | None:
        """What the verifier rejected and accepted (None when signing is off)."""
        return self.verifier.counters if self.verifier is not None else None

    @property
    def rx_frames(self) -> int:
        """Frames accepted on all channels."""
        return sum(c.parser.stats.frames - c.parser.stats.rejected for c in self._channels)

    @property
    def tx_datagrams(self) -> int:
        """Datagrams sent on all channels."""
        return sum(c.sock.tx_datagrams for c in self._channels)

    def close(self) -> None:
        """Close every socket (idempotent)."""
        for channel in self._channels:
            channel.sock.close()
        self._channels = []
