"""The coordinator's byte-level sans-IO core, shaped like aioquic's connection.

Bytes in: ``receive_datagram(data, path, now_s)`` for every datagram (or stream chunk) a link
delivers. Bytes out: ``datagrams_to_send(now_s)`` returns (packet, path) pairs. Time:
``next_timer()`` is the mission time of the next control tick (None: waiting for the lockstep
simulator), ``handle_timer(now_s)`` runs it. Nothing here touches a socket or reads a clock, so
a test drives a whole flight (signing, routing, the tlog included) on virtual time.

It owns what sits between the links and the `CoordinatorSession`: framing and parsing (one
`FrameParser` per link, datagram or stream), signature checks, the one path table (routing by
system id; a vehicle heard on a second path has an alternate path), the lockstep handshake,
stream-rate requests with ACK and retry, the GCS heartbeat (sent from the control tick, so a
hung coordinator looks dead to the vehicles) and packing. Paths are (link index, peer
address); the adapter (``gcs_swarm.fly``) maps them to sockets.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs_swarm.mavlink import FrameParser, Packer, SigningKey, TlogWriter
from gcs_swarm.mavlink.codec import Packable
from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2
from gcs_swarm.mavlink.signing import SignatureVerifier, SigningCounters
from gcs_swarm.vehicles.proxy import CONSUMED_MESSAGE_IDS, HEARTBEAT, LOCAL_POSITION_NED

from .link_quality import LinkQuality
from .lockstep import SIM_LOCKSTEP_STATUS, LockstepGate
from .paths import Path, PathTable
from .session import GCS_COMPONENT_ID, GCS_SYSTEM_ID, CoordinatorSession
from .streams import StreamRequests

COMMAND_ACK, PARAM_VALUE = 77, 22
#: LOCAL_POSITION_NED's payload, wire order = declared order: time_boot_ms, x, y, z, vx, vy, vz
_LPN = mavlink2.MAVLink_local_position_ned_message.unpacker
assert list(mavlink2.MAVLink_local_position_ned_message.orders) == list(range(7))
#: what the coordinator decodes; everything else is checked, counted and logged raw
WANTED_IDS = CONSUMED_MESSAGE_IDS | {COMMAND_ACK, PARAM_VALUE, SIM_LOCKSTEP_STATUS}
#: telemetry streams requested from each vehicle (message id -> rate Hz; 0 = switch off a
#: stream PX4 sends by default that the coordinator never reads: parsing is most of its cost;
#: the velocity and position forms need no attitude). ATTITUDE and ATTITUDE_TARGET come at a
#: low rate for flight.tlog only (attitude.png and thrust.png; not decoded here), and so does
#: GLOBAL_POSITION_INT: the track QGroundControl draws when it replays the tlog.
PLOT_STREAM_HZ = 5.0
STREAM_RATES_HZ = {32: 30.0, 1: 2.0, 245: 2.0, 242: 0.5, 49: 0.5, 147: 1.0,
                   30: PLOT_STREAM_HZ, 83: PLOT_STREAM_HZ, 33: PLOT_STREAM_HZ,
                   31: 0.0, 74: 0.0, 141: 0.0, 85: 0.0, 24: 0.0, 230: 0.0, 2: 0.0}
#: the attitude form closes the loop on position, velocity and attitude at its own >= 50 Hz
ATTITUDE_STREAM_RATES_HZ = {**STREAM_RATES_HZ, 32: 50.0, 31: 50.0}
#: asked for once at connection (MAV_CMD_REQUEST_MESSAGE): the vehicle's origin and home,
#: so positions are known without waiting for the slow streams
REQUEST_ONCE_IDS = (49, 242)
HEARTBEAT_PERIOD_S = 1.0  # mission s (MAVLink's 1 Hz)
#: HEARTBEAT of a ground station: MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, MAV_STATE_ACTIVE
GCS_HEARTBEAT = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


def stream_rates_hz(form: str) -> dict[int, float]:
    """Message id -> requested rate (Hz; 0 = off) for a setpoint form."""
    return ATTITUDE_STREAM_RATES_HZ if form == "attitude" else STREAM_RATES_HZ


@dataclass(frozen=True)
class LinkSpec:
    """What the core needs to know of a link: bytes arrive as a stream (TCP, serial) or as
    datagrams, and the path that exists before anything is heard (a ``udpout`` remote or
    the point-to-point line), if any."""

    stream: bool = False
    fixed_path: Path | None = None


class CoordinatorCore:
    """One `CoordinatorSession` behind bytes and paths (see the module docstring).

    ``links``: one `LinkSpec` per link (index = path's link index). ``lockstep``: the gate of
    a lockstep simulator (None: free-running; ticks every period of the mission clock).
    ``on_vehicle_time``: called with (system id, time_boot_ms) of every mission vehicle's
    LOCAL_POSITION_NED (a clock that follows a free-running simulator uses it).
    """

    def __init__(self, session: CoordinatorSession, links: Sequence[LinkSpec], *,
                 signing_key: SigningKey | None = None, tlog: TlogWriter | None = None,
                 lockstep: LockstepGate | None = None,
                 on_vehicle_time: Callable[[int, int], None] | None = None) -> None:
        self.session = session
        self.links = list(links)
        # one replay state for every link: a stream is the vehicle's (system, component,
        # link id) whichever transport carries it, so a frame captured on one link and
        # replayed on another is a replay too (a copy heard on an alternate path as well)
        self.verifier = SignatureVerifier(signing_key) if signing_key else None
        self.parsers = [FrameParser(wanted_ids=WANTED_IDS, verifier=self.verifier)
                        for _ in self.links]
        self.packer = Packer(GCS_SYSTEM_ID, GCS_COMPONENT_ID, signing_key=signing_key)
        self.paths = PathTable(s.fixed_path for s in self.links if s.fixed_path is not None)
        self.tlog = tlog
        self.lockstep = lockstep
        self.streams = StreamRequests(session.fleet, REQUEST_ONCE_IDS,
                                      stream_rates_hz(session.loop.form))
        self._on_vehicle_time = on_vehicle_time
        self.period_s = 1.0 / session.tick_rate_hz
        self._next_tick_s = 0.0
        self._next_heartbeat_s = 0.0
        self._out: list[tuple[bytes, Path]] = []
        self.unroutable = 0  # packets for a system id no path is known to
        self.link_quality = LinkQuality()  # packets lost from each vehicle (sequence gaps)

    # -- bytes in ------------------------------------------------------------------------

    def receive_datagram(self, data: bytes, path: Path, now_s: float) -> None:
        """Everything one datagram (or stream chunk) of link ``path[0]`` carries."""
        link = path[0]
        parser = self.parsers[link]
        if self.links[link].stream:
            frames = parser.feed(data)
        else:
            # most datagrams are one vehicle's LOCAL_POSITION_NED: its seven numbers go
            # straight to the vehicle, without a message object (the same checks first)
            lpn = parser.datagram_fields(data, LOCAL_POSITION_NED, _LPN)
            if lpn is not None:
                self._local_position(data, path, now_s, *lpn)
                return
            frames = parser.feed_datagram(data)
        if not frames:
            return
        tlog, paths, session, quality = self.tlog, self.paths, self.session, self.link_quality
        own = GCS_SYSTEM_ID
        vehicles = session.fleet.vehicles
        for frame in frames:
            if tlog is not None:
                tlog.write(frame.raw)
            sys_id = frame.sys_id
            if sys_id == own:
                continue  # our own packets echoed by a router
            msg_id = frame.msg_id
            quality.note(sys_id, frame.comp_id, frame.seq, radio=msg_id != SIM_LOCKSTEP_STATUS)
            paths.heard(sys_id, path, now_s)
            msg = frame.msg
            if msg is None:
                continue
            if msg_id == HEARTBEAT and frame.comp_id == 1:
                paths.heard_heartbeat(sys_id, path, frame.seq, now_s)
                if paths.conflicts:  # two vehicles with one system id: the phases abort
                    session.fleet.duplicates |= paths.conflicts
            elif msg_id == SIM_LOCKSTEP_STATUS:
                if self.lockstep is not None:
                    self._queue(self.lockstep.on_status(sys_id, msg), now_s)
                continue
            if (msg_id == LOCAL_POSITION_NED and self._on_vehicle_time is not None
                    and sys_id in vehicles):
                self._on_vehicle_time(sys_id, msg.time_boot_ms)
            session.handle(msg, now_s)

    def _local_position(self, raw: bytes, path: Path, now_s: float, sys_id: int, comp_id: int,
                        values: tuple[object, ...]) -> None:
        """A LOCAL_POSITION_NED datagram, as the loop of `receive_datagram` handles it."""
        if self.tlog is not None:
            self.tlog.write(raw)
        if sys_id == GCS_SYSTEM_ID:
            return
        self.link_quality.note(sys_id, comp_id, raw[4])  # (MAVLink 2's sequence byte)
        self.paths.heard(sys_id, path, now_s)
        proxy = self.session.fleet.vehicles.get(sys_id)
        if proxy is None:
            return  # only an autopilot HEARTBEAT makes a vehicle known
        t_ms, x, y, z, vx, vy, vz = values
        if self._on_vehicle_time is not None:
            self._on_vehicle_time(sys_id, t_ms)  # type: ignore[arg-type]
        proxy.on_local_position(t_ms, x, y, z, vx, vy, vz, now_s)  # type: ignore[arg-type]

    # -- time ----------------------------------------------------------------------------

    def next_timer(self) -> float | None:
        """Mission time of the next control tick; None while a lockstep simulator has not
        reached it (the next datagram may change that)."""
        if self.session.finished:
            return None
        if self.lockstep is not None:
            return self.lockstep.due_s()
        return self._next_tick_s

    def handle_timer(self, now_s: float) -> None:
        """Run the control tick if it is due at ``now_s`` (mission s)."""
        if self.session.finished:
            return
        if self.lockstep is not None:
            due = self.lockstep.due_s()
            if due is None:
                return
            self._tick(due)
            self._queue(self.lockstep.advance(), due)
            return
        if now_s < self._next_tick_s:
            return
        self._tick(now_s)
        self._next_tick_s += self.period_s
        if self._next_tick_s <= now_s:  # overloaded: skip missed ticks, never burst them
            self._next_tick_s = now_s + self.period_s

    def _tick(self, now_s: float) -> None:
        self.streams.poll(now_s)
        out = self.session.tick(now_s)
        self.streams.poll(now_s)  # what the tick's messages answered starts at once
        out.extend(self.session.fleet.take_outbox())
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
            raw = self._pack_one(GCS_HEARTBEAT)
            self._out.extend((raw, p) for p in self.paths.broadcast())
        self._queue(out, now_s)

    def regrant(self) -> None:
        """Send the last lockstep grants again (one may have been lost)."""
        if self.lockstep is not None:
            self._queue(self.lockstep.grants(), self.lockstep.now_s)

    @property
    def finished(self) -> bool:
        """The mission is DONE or ABORTED."""
        return self.session.finished

    @property
    def signing_counters(self) -> SigningCounters | None:
        """What the signature verifier accepted and rejected, by reason (None: unsigned)."""
        return None if self.verifier is None else self.verifier.counters

    # -- bytes out -----------------------------------------------------------------------

    def datagrams_to_send(self, now_s: float) -> list[tuple[bytes, Path]]:
        """Every packet queued since the last call, in order, with its path."""
        out, self._out = self._out, []
        return out

    def _pack_one(self, msg: MAVLinkMessage) -> bytes:
        raw = self.packer.pack(msg)
        if self.tlog is not None:
            self.tlog.write(raw)
        return raw

    def _queue(self, msgs: list[tuple[int, Packable]], now_s: float) -> None:
        """Pack (target system id, message)s in one batch and route each to its vehicle's
        path; a message for a system id never heard is dropped and counted."""
        if not msgs:
            return
        paths = self.paths.route_many([sid for sid, _ in msgs], now_s)
        routed = [(path, msg) for path, (_, msg) in zip(paths, msgs, strict=True)
                  if path is not None]
        self.unroutable += len(msgs) - len(routed)
        raws = self.packer.pack_many([m for _, m in routed])
        tlog = self.tlog
        if tlog is not None:
            for raw in raws:
                tlog.write(raw)
        self._out.extend(zip(raws, [path for path, _ in routed], strict=True))
