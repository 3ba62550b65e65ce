"""Test double: a sans-IO kinematic PX4 answering as px4-mavlink.md describes (arm, NAV_TAKEOFF,
DO_SET_MODE with the offboard-signal rule, NAV_LAND with auto-disarm, setpoints applied only in
OFFBOARD, offboard loss -> RTL/CRITICAL). Packets travel as real bytes through the codec."""

from __future__ import annotations

import math

import numpy as np
import pymap3d

from gcs_swarm.map_projection import LocalGeodetic
from gcs_swarm.mavlink import FrameParser, Packer
from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.autopilots.base import FlightMode
from gcs_swarm.vehicles.autopilots.px4 import custom_mode_of


class FakePx4:
    def __init__(self, sys_id: int, spawn: Origin, *, refuse_arm: bool = False,
                 of_loss_t_s: float = 1.0, autopilot_id: int = 12,
                 params: dict[str, float] | None = None) -> None:
        self.sys_id = sys_id
        self.origin = spawn
        self.packer = Packer(sys_id, 1)
        self.parser = FrameParser()
        self.pos_ned = np.zeros(3)
        self.vel_ned = np.zeros(3)
        self.mode = FlightMode.HOLD
        self.armed = False
        self.critical = False
        self.refuse_arm = refuse_arm
        self.of_loss_t_s = of_loss_t_s
        self.autopilot_id = autopilot_id
        #: parameters by name (REAL32); a read of any other name goes unanswered, as on PX4
        self.params = {"COM_OF_LOSS_T": of_loss_t_s, **(params or {})}
        self.takeoff_down_m = 0.0
        self.sp_time_s = -math.inf
        self.sp: MAVLinkMessage | None = None
        self.alive = True
        #: False: heartbeats and the rest go on, LOCAL_POSITION_NED stops (a stalled stream)
        self.streams_position = True
        self._next_hb = 0.0
        self.received: list[MAVLinkMessage] = []

    # coordinator -> vehicle
    def receive(self, raw: bytes, now_s: float) -> list[bytes]:
        if not self.alive:
            return []
        out = []
        for frame in self.parser.feed_datagram(raw):
            msg = frame.msg
            assert msg is not None
            if getattr(msg, "target_system", self.sys_id) not in (0, self.sys_id):
                continue
            self.received.append(msg)
            t = msg.get_type()
            if t == "COMMAND_LONG":
                out.append(self._ack(msg.command, self._command(msg, now_s)))
            elif t == "SET_POSITION_TARGET_LOCAL_NED":
                self.sp, self.sp_time_s = msg, now_s
            elif t in ("PARAM_REQUEST_READ", "PARAM_SET"):
                name = msg.param_id
                key = name if isinstance(name, str) else bytes(name).decode()
                name = name.encode() if isinstance(name, str) else bytes(name)
                if t == "PARAM_SET":
                    value, ptype = msg.param_value, msg.param_type
                elif key in self.params:
                    value, ptype = self.params[key], 9
                else:
                    continue
                out.append(self.packer.pack(mavlink2.MAVLink_param_value_message(
                    name, value, ptype, 2, 0)))
        return out

    def _command(self, msg: MAVLinkMessage, now_s: float) -> int:
        c = msg.command
        if c == 400:
            if msg.param1 == 1.0:
                if self.refuse_arm:
                    return 1
                self.armed = True
            else:
                self.armed = False
            return 0
        if c == 22:
            self.takeoff_down_m = -(msg.param7 - self.origin.alt_m)
            self.mode = FlightMode.TAKEOFF
            return 0
        if c == 21:
            self.mode = FlightMode.LAND
            return 0
        if c == 176:
            main, sub = int(msg.param2), int(msg.param3)
            if (main, sub) == (6, 0):
                if now_s - self.sp_time_s > self.of_loss_t_s:
                    return 1
                self.mode = FlightMode.OFFBOARD
            else:
                self.mode = {(4, 3): FlightMode.HOLD, (4, 6): FlightMode.LAND,
                             (4, 5): FlightMode.LAND}.get((main, sub), self.mode)
            return 0
        return 3

    def _ack(self, command: int, result: int) -> bytes:
        return self.packer.pack(mavlink2.MAVLink_command_ack_message(command, result, 0, 0,
                                                                    245, 190))

    # vehicle -> coordinator
    def step(self, now_s: float, dt: float) -> list[bytes]:
        if not self.alive:
            return []
        self._physics(now_s, dt)
        p = self.packer
        out = [p.pack(mavlink2.MAVLink_local_position_ned_message(
            int(now_s * 1e3), *self.pos_ned, *self.vel_ned))] if self.streams_position else []
        if now_s >= self._next_hb:
            self._next_hb = now_s + 1.0
            base = 1 | (128 if self.armed else 0)
            status = 5 if self.critical else (4 if self.armed else 3)
            out.append(p.pack(mavlink2.MAVLink_heartbeat_message(
                2, self.autopilot_id, base, custom_mode_of(self.mode), status, 3)))
            o = self.origin
            out.append(p.pack(mavlink2.MAVLink_gps_global_origin_message(
                round(o.lat_deg * 1e7), round(o.lon_deg * 1e7), round(o.alt_m * 1e3), 0)))
            out.append(p.pack(mavlink2.MAVLink_home_position_message(
                round(o.lat_deg * 1e7), round(o.lon_deg * 1e7), round(o.alt_m * 1e3),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)))
            landed = 1 if self.pos_ned[2] > -0.05 and self.mode is not FlightMode.TAKEOFF else 2
            out.append(p.pack(mavlink2.MAVLink_extended_sys_state_message(0, landed)))
            out.append(p.pack(mavlink2.MAVLink_sys_status_message(
                0x2F, 0x2F, 0x1000002F, 0, 16200, -1, 90, 0, 0, 0, 0, 0, 0)))
        return out

    def _physics(self, now_s: float, dt: float) -> None:
        vel = np.zeros(3)
        if self.armed:
            if self.mode is FlightMode.TAKEOFF:
                err = self.takeoff_down_m - self.pos_ned[2]
                vel[2] = np.clip(err * 2.0, -1.5, 1.5)
                if abs(err) < 0.05:
                    self.mode = FlightMode.HOLD
            elif self.mode is FlightMode.LAND:
                vel[2] = 0.7
            elif self.mode is FlightMode.OFFBOARD:
                if now_s - self.sp_time_s > self.of_loss_t_s:
                    self.mode, self.critical = FlightMode.RTL, True
                elif self.sp is not None:
                    sp = self.sp
                    vel = np.array([sp.vx, sp.vy, sp.vz])
                    if not sp.type_mask & 0x7:  # position used: P control + feed-forward
                        vel = vel + 1.5 * (np.array([sp.x, sp.y, sp.z]) - self.pos_ned)
                    speed = np.linalg.norm(vel)
                    vel = vel * min(1.0, 5.0 / max(speed, 1e-9))
        self.pos_ned = self.pos_ned + vel * dt
        if self.pos_ned[2] > 0.0:
            self.pos_ned[2] = 0.0
            if self.armed and self.mode is FlightMode.LAND:
                self.armed, self.mode = False, FlightMode.HOLD
        self.vel_ned = vel

    def enu_in(self, mission: Origin) -> np.ndarray:
        """Where the vehicle is in a mission frame (its NED is PX4's map projection)."""
        lat, lon, alt = LocalGeodetic(self.origin.lat_deg, self.origin.lon_deg,
                                      self.origin.alt_m).geodetic_from_ned(*self.pos_ned)
        return np.array(pymap3d.geodetic2enu(lat, lon, alt, mission.lat_deg, mission.lon_deg,
                                             mission.alt_m))


def spawn_origin(mission: Origin, enu_m) -> Origin:
    lat, lon, alt = pymap3d.enu2geodetic(*enu_m, mission.lat_deg, mission.lon_deg, mission.alt_m)
    return Origin(float(lat), float(lon), float(alt))


def run_session(session, vehicles: list[FakePx4], t_end: float, on_tick=None,
                dt: float = 0.05) -> float:
    """Steps ``session`` and the fake vehicles together on an explicit clock (real bytes
    both ways) until ``t_end`` or the session finishes; returns the last time."""
    packer = Packer(245, 190)
    parser = FrameParser()
    by_id = {v.sys_id: v for v in vehicles}
    t = 0.0
    while t < t_end and not session.finished:
        for v in vehicles:
            for raw in v.step(t, dt):
                for frame in parser.feed_datagram(raw):
                    session.handle(frame.msg, t)
        for sid, msg in session.tick(t):
            raw = packer.pack(msg)
            for reply in by_id[sid].receive(raw, t):
                for frame in parser.feed_datagram(reply):
                    session.handle(frame.msg, t)
        if on_tick is not None:
            on_tick(t)
        t = round(t + dt, 6)
    return t


class FleetLink:
    """A `Fleet` and fake PX4s joined by real bytes on an explicit clock, for tests that step
    the lifecycle or the policy without a session: ``telemetry(t)`` moves one step of every
    vehicle's telemetry in, ``deliver(t)`` moves the fleet's outbox out and the replies in,
    ``hold_setpoints(t)`` streams a hold-in-place position setpoint to the given vehicles
    (the session's job in a real run)."""

    def __init__(self, fleet, vehicles: list[FakePx4], dt: float = 0.05) -> None:
        self.fleet = fleet
        self.by_id = {v.sys_id: v for v in vehicles}
        self.dt = dt
        self._packer = Packer(245, 190)
        self._parser = FrameParser()

    def _handle(self, raw: bytes, t: float) -> None:
        for frame in self._parser.feed_datagram(raw):
            self.fleet.handle(frame.msg, t)

    def telemetry(self, t: float) -> None:
        for v in self.by_id.values():
            for raw in v.step(t, self.dt):
                self._handle(raw, t)

    def deliver(self, t: float) -> None:
        for sid, msg in self.fleet.take_outbox():
            for reply in self.by_id[sid].receive(self._packer.pack(msg), t):
                self._handle(reply, t)

    def hold_setpoints(self, t: float, sys_ids) -> None:
        from gcs_swarm.vehicles.setpoints import encode_setpoint, position_velocity_setpoint

        for sid in sys_ids:
            v = self.fleet.vehicles[sid]
            if v.frame is not None and v.pos_enu_m is not None:
                sp = position_velocity_setpoint(v.frame, v.pos_enu_m, np.zeros(3))
                self.fleet.send(sid, encode_setpoint(sp, sid, 1, int(t * 1e3)))
