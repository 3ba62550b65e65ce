"""Scripted calibration sequences flown the same way on real PX4 SITL and on the stand-in.

A :class:`Pilot` speaks raw MAVLink (pymavlink) to one vehicle through a :class:`Link`: either
UDP to a PX4 instance (:class:`UdpLink`, wall clock) or an explicitly stepped stand-in world
(:class:`WorldLink`, simulation clock, deterministic). :func:`calibration_flight` flies

1. boot: heading and position at rest; DO_SET_MODE OFFBOARD while disarmed with no setpoint
   stream (PX4 v1.16 accepts it), then back to Hold;
2. take-off in OFFBOARD: position setpoint 3 m above the ground at 20 Hz, OFFBOARD, arm; the
   time from arming until 2.7 m;
3. hover at 8 m for 15 s: EKF-like noise of LOCAL_POSITION_NED (altitude, horizontal wander)
   and GLOBAL_POSITION_INT.relative_alt against -z;
4. offboard loss: 1 m/s north (velocity setpoints) for 5 s, then silence: when and to which
   mode the vehicle leaves OFFBOARD, how far it drifts, how fast it sinks;
5. setpoints resume (back to OFFBOARD?) at 6 m, then NAV_LAND: touchdown and auto-disarm.

and returns the figures (vehicle seconds, metres) as a dict.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_swarm.mavlink import FrameParser

M = mavlink
GCS_SYS, GCS_COMP = 245, 190
MODE_OFFBOARD = 6 << 16
MODE_POSCTL = 3 << 16
MODE_ALTCTL = 2 << 16
MODE_HOLD = (4 << 16) | (3 << 24)
MODE_RTL = (4 << 16) | (5 << 24)
MODE_LAND = (4 << 16) | (6 << 24)
MODE_LABELS = {MODE_OFFBOARD: "OFFBOARD", MODE_POSCTL: "POSCTL", MODE_ALTCTL: "ALTCTL",
               MODE_HOLD: "HOLD", MODE_RTL: "RTL", MODE_LAND: "LAND",
               (4 << 16) | (2 << 24): "TAKEOFF", (4 << 16) | (8 << 24): "DESCEND"}
MASK_POSITION = 0x09F8  # MAVSDK set_position_ned: x, y, z and yaw
MASK_VELOCITY = 0x09C7  # MAVSDK set_velocity_ned: vx, vy, vz and yaw
SETPOINT_PERIOD_S = 0.05  # MAVSDK's 20 Hz
TAKEOFF_TARGET_M = 3.0
TAKEOFF_MARK_M = 2.7
HOVER_M = 8.0
LAND_FROM_M = 6.0
LOSS_WATCH_S = 5.0  # PX4 sinks ~0.7 m/s in POSCTL afterwards: keep well above ground
HOVER_S = 15.0
LOSS_SPEED_MPS = 1.0
LOSS_RUN_S = 5.0


class Link(Protocol):
    """One vehicle's MAVLink link with its clock (vehicle seconds)."""

    def now_s(self) -> float: ...
    def send(self, msg: Any) -> None: ...
    def recv(self) -> list[Any]: ...
    def wait(self, dt_s: float) -> None: ...


class UdpLink:
    """A PX4 SITL instance's API link: listen on 127.0.0.1:``port`` (14540 + i), answer the
    sender. Time is the wall clock (PX4 SITL runs in real time)."""

    def __init__(self, port: int = 14540) -> None:
        import socket

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.peer: tuple[str, int] | None = None
        self.parser = FrameParser()
        self.codec = M.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self.t0 = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self.t0

    def send(self, msg: Any) -> None:
        if self.peer is not None:
            self.sock.sendto(msg.pack(self.codec), self.peer)

    def recv(self) -> list[Any]:
        out = []
        while True:
            try:
                data, self.peer = self.sock.recvfrom(65535)
            except BlockingIOError:
                return out
            out.extend(f.msg for f in self.parser.feed_datagram(data)
                       if f.msg is not None and f.comp_id == 1)

    def wait(self, dt_s: float) -> None:
        time.sleep(dt_s)

    def close(self) -> None:
        self.sock.close()


class WorldLink:
    """Vehicle 0 of an explicitly stepped stand-in world (no sockets, simulation time)."""

    def __init__(self, seed: int = 0, **config: Any) -> None:
        from sim_bridge.clock import SimClock
        from sim_bridge.world import SimConfig, build_world

        self._raw: list[bytes] = []
        self.world = build_world(SimConfig(count=1, seed=seed, **config),
                                 lambda i, raw: self._raw.append(raw), SimClock(1.0))
        self.parser = FrameParser()
        self.in_parser = FrameParser()
        self.codec = M.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self._on_ground = True
        #: simulation times of each touchdown (the body resting on the ground again)
        self.contacts_s: list[float] = []

    def now_s(self) -> float:
        return self.world.clock.now_s

    def send(self, msg: Any) -> None:
        self.world.receive(0, self.in_parser.feed_datagram(msg.pack(self.codec)))

    def recv(self) -> list[Any]:
        raw, self._raw = self._raw, []
        return [f.msg for r in raw for f in self.parser.feed_datagram(r) if f.msg is not None]

    def wait(self, dt_s: float) -> None:
        end = self.world.clock.now_s + dt_s - 1e-9
        world = self.world
        while world.clock.now_s < end:
            world.step()
            on_ground = bool(world.state.on_ground[0])
            if on_ground and not self._on_ground:
                self.contacts_s.append(world.clock.now_s)
            self._on_ground = on_ground


@dataclass
class Log:
    """What the vehicle said, stamped with the link's clock (s)."""

    modes: list[tuple[float, int, bool]] = field(default_factory=list)  # custom_mode, armed
    lpn: list[tuple[float, float, float, float, float, float, float]] = field(
        default_factory=list)  # t, x, y, z, vx, vy, vz
    rel_alt: list[tuple[float, float]] = field(default_factory=list)
    landed: list[tuple[float, int]] = field(default_factory=list)
    yaw: list[tuple[float, float]] = field(default_factory=list)
    acks: list[tuple[float, int, int]] = field(default_factory=list)  # t, command, result
    home: bool = False


class Pilot:
    """Streams a setpoint at 20 Hz (when set) and a GCS heartbeat at 1 Hz; logs telemetry."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.log = Log()
        self.setpoint: tuple[int, tuple[float, ...]] | None = None  # (type_mask, values)
        self._next_sp_s = 0.0
        self._next_hb_s = 0.0

    def _absorb(self) -> None:
        t = self.link.now_s()
        lg = self.log
        for m in self.link.recv():
            kind = m.get_type()
            if kind == "HEARTBEAT":
                armed = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                if not lg.modes or lg.modes[-1][1:] != (m.custom_mode, armed):
                    lg.modes.append((t, m.custom_mode, armed))
            elif kind == "LOCAL_POSITION_NED":
                lg.lpn.append((t, m.x, m.y, m.z, m.vx, m.vy, m.vz))
            elif kind == "GLOBAL_POSITION_INT":
                lg.rel_alt.append((t, m.relative_alt / 1000.0))
            elif kind == "EXTENDED_SYS_STATE":
                if not lg.landed or lg.landed[-1][1] != m.landed_state:
                    lg.landed.append((t, m.landed_state))
            elif kind == "ATTITUDE":
                lg.yaw.append((t, m.yaw))
            elif kind == "COMMAND_ACK":
                lg.acks.append((t, m.command, m.result))
            elif kind == "HOME_POSITION":
                lg.home = True

    def tick(self, dt_s: float = 0.01) -> None:
        self.link.wait(dt_s)
        now = self.link.now_s()
        if now >= self._next_hb_s:
            self.link.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                       0, 0, M.MAV_STATE_ACTIVE, 3))
            self._next_hb_s = now + 1.0
        if self.setpoint is not None and now >= self._next_sp_s:
            mask, v = self.setpoint
            self.link.send(M.MAVLink_set_position_target_local_ned_message(
                int(now * 1000) & 0xFFFFFFFF, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, *v))
            self._next_sp_s = now + SETPOINT_PERIOD_S
        self._absorb()

    def run_for(self, dur_s: float) -> None:
        end = self.link.now_s() + dur_s
        while self.link.now_s() < end:
            self.tick()

    def run_until(self, pred: Callable[[], bool], timeout_s: float, what: str) -> float:
        """Tick until ``pred()``; the link time it became true."""
        end = self.link.now_s() + timeout_s
        while not pred():
            if self.link.now_s() > end:
                raise TimeoutError(what)
            self.tick()
        return self.link.now_s()

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int:
        """COMMAND_LONG to system 1 (retried every 0.5 s like MAVSDK); its MAV_RESULT."""
        p = [*params, *([0.0] * (7 - len(params)))]
        seen = len(self.log.acks)
        end = self.link.now_s() + timeout_s
        while self.link.now_s() < end:
            self.link.send(M.MAVLink_command_long_message(1, 1, command, 0, *p))
            retry = self.link.now_s() + 0.5
            while self.link.now_s() < retry:
                self.tick()
                for _, cmd, result in self.log.acks[seen:]:
                    if cmd == command:
                        return result
        raise TimeoutError(f"no ACK for command {command}")

    # -- views -----------------------------------------------------------------------------------
    def ned(self) -> tuple[float, float, float]:
        _, x, y, z, *_ = self.log.lpn[-1]
        return x, y, z

    def mode(self) -> int:
        return self.log.modes[-1][1] if self.log.modes else -1

    def armed(self) -> bool:
        return bool(self.log.modes and self.log.modes[-1][2])

    def hold_position(self, n: float, e: float, d: float) -> None:
        self.setpoint = (MASK_POSITION, (n, e, d, 0, 0, 0, 0, 0, 0, 0.0, 0.0))


def _window(rows: list[tuple[float, ...]], a_s: float, b_s: float) -> np.ndarray:
    arr = np.array([r for r in rows if a_s <= r[0] <= b_s], dtype=float)
    return arr.reshape(-1, len(rows[0])) if rows else np.zeros((0, 1))


def calibration_flight(pilot: Pilot) -> dict[str, Any]:
    """Fly the sequence of the module docstring; the measured figures."""
    out: dict[str, Any] = {}
    lg = pilot.log
    pilot.run_until(lambda: lg.home and len(lg.lpn) > 0 and len(lg.yaw) > 0
                    and len(lg.modes) > 0, 60.0, "no position / home")
    t = pilot.link.now_s()
    pilot.run_for(1.0)
    rest = _window(lg.lpn, t, t + 1.0)
    ground_z = float(rest[:, 3].mean())
    n0, e0 = float(rest[:, 1].mean()), float(rest[:, 2].mean())
    yaws = _window(lg.yaw, t, t + 1.0)[:, 1]
    out["spawn_heading_deg"] = math.degrees(math.atan2(np.sin(yaws).mean(),
                                                       np.cos(yaws).mean())) % 360.0
    out["boot_mode"] = MODE_LABELS.get(pilot.mode(), str(pilot.mode()))

    # 1. OFFBOARD while disarmed with no setpoint stream
    out["offboard_disarmed_no_stream_result"] = pilot.command(
        M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    pilot.run_for(1.5)
    out["offboard_disarmed_mode"] = MODE_LABELS.get(pilot.mode(), str(pilot.mode()))
    pilot.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3)  # back to Hold
    pilot.run_for(1.0)

    # 2. take-off in OFFBOARD
    pilot.hold_position(n0, e0, ground_z - TAKEOFF_TARGET_M)
    pilot.run_for(1.0)
    out["offboard_with_stream_result"] = pilot.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    pilot.run_until(lambda: pilot.mode() == MODE_OFFBOARD, 3.0, "not in OFFBOARD")
    out["arm_result"] = pilot.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t_arm = lg.acks[-1][0]  # the ACK (HEARTBEAT, at 1 Hz, shows it up to 1 s later)
    pilot.run_until(pilot.armed, 3.0, "not armed")
    t_mark = pilot.run_until(lambda: ground_z - pilot.ned()[2] >= TAKEOFF_MARK_M, 30.0,
                             "no climb to 2.7 m")
    out["takeoff_to_2p7_s"] = t_mark - t_arm
    pilot.run_for(6.0)
    climb = _window(lg.lpn, t_arm, t_arm + 12.0)
    out["takeoff_max_alt_m"] = float(ground_z - climb[:, 3].min())
    out["takeoff_max_climb_mps"] = float(-climb[:, 6].min())

    # 3. hover at 8 m
    pilot.hold_position(n0, e0, ground_z - HOVER_M)
    pilot.run_for(6.0)
    t_h = pilot.link.now_s()
    pilot.run_for(HOVER_S)
    hover = _window(lg.lpn, t_h, t_h + HOVER_S)
    alt = ground_z - hover[:, 3]
    out["hover_alt_dev_max_m"] = float(np.abs(alt - alt.mean()).max())
    out["hover_alt_rms_m"] = float(alt.std())
    horiz = hover[:, 1:3] - hover[:, 1:3].mean(axis=0)
    out["hover_horiz_dev_max_m"] = float(np.linalg.norm(horiz, axis=1).max())
    rel = _window(lg.rel_alt, t_h, t_h + HOVER_S)
    out["hover_rel_alt_m"] = float(rel[:, 1].mean())
    out["hover_minus_z_m"] = float(-hover[:, 3].mean())

    # 4. offboard loss while flying 1 m/s north
    pilot.setpoint = (MASK_VELOCITY, (0, 0, 0, LOSS_SPEED_MPS, 0, 0, 0, 0, 0, 0.0, 0.0))
    pilot.run_for(LOSS_RUN_S)
    t_stop = pilot.link.now_s()
    p_stop = pilot.ned()
    out["loss_speed_at_stop_mps"] = float(np.hypot(*lg.lpn[-1][4:6]))
    pilot.setpoint = None
    t_leave = pilot.run_until(lambda: pilot.mode() != MODE_OFFBOARD, 10.0, "stayed in OFFBOARD")
    out["loss_leave_offboard_s"] = t_leave - t_stop
    out["loss_mode"] = MODE_LABELS.get(pilot.mode(), str(pilot.mode()))
    pilot.run_for(LOSS_WATCH_S)
    after = _window(lg.lpn, t_stop, t_leave + LOSS_WATCH_S)
    out["loss_drift_m"] = float(np.hypot(after[:, 1] - p_stop[0], after[:, 2] - p_stop[1]).max())
    late = _window(lg.lpn, t_leave + 2.0, t_leave + LOSS_WATCH_S)
    out["loss_sink_mps"] = float((late[-1, 3] - late[0, 3]) / (late[-1, 0] - late[0, 0]))
    out["loss_climb_m"] = float(p_stop[2] - after[:, 3].min())

    # 5. setpoints again, then land
    pilot.hold_position(*pilot.ned())
    t_resume = pilot.link.now_s()
    try:
        t_back = pilot.run_until(lambda: pilot.mode() == MODE_OFFBOARD, 5.0, "")
        out["resume_back_to_offboard_s"] = t_back - t_resume
    except TimeoutError:
        out["resume_back_to_offboard_s"] = None
    pilot.hold_position(n0, e0, ground_z - LAND_FROM_M)
    pilot.run_until(lambda: abs(ground_z - pilot.ned()[2] - LAND_FROM_M) < 0.3, 20.0, "no climb")
    pilot.run_for(3.0)
    pilot.setpoint = None
    t_land = pilot.link.now_s()
    out["land_result"] = pilot.command(M.MAV_CMD_NAV_LAND)
    t_disarm = pilot.run_until(lambda: not pilot.armed(), 90.0, "no auto-disarm")
    pilot.run_for(1.0)
    ground = next((t for t, s in lg.landed if t > t_land and s == M.MAV_LANDED_STATE_ON_GROUND),
                  math.nan)
    rel = np.array([r for r in lg.rel_alt if r[0] >= t_land])
    final = rel[-5:, 1].mean()
    touch = float(rel[np.argmax(rel[:, 1] <= final + 0.15), 0])
    out["land_from_m"] = float(rel[0, 1] - final)
    out["land_cmd_to_touchdown_s"] = touch - t_land
    out["touchdown_to_disarm_s"] = t_disarm - touch
    out["landed_state_to_disarm_s"] = t_disarm - ground
    out["land_cmd_to_disarm_s"] = t_disarm - t_land
    contacts = [t for t in getattr(pilot.link, "contacts_s", []) if t > t_land]
    if contacts:  # the stand-in knows when the body touched the ground
        out["contact_to_disarm_s"] = t_disarm - contacts[0]
    land = _window(lg.lpn, t_land, t_disarm + 1.0)
    out["land_profile"] = [(round(float(r[0] - t_land), 2), round(float(ground_z - r[3]), 2),
                            round(float(r[6]), 2)) for r in land[::10]]
    out["landed_states"] = [(round(t - t_land, 2), s) for t, s in lg.landed if t >= t_land]
    out["modes"] = [(round(t, 2), MODE_LABELS.get(m, str(m)), a) for t, m, a in lg.modes]
    return out
