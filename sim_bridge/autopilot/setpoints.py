"""Offboard setpoints: decoding SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET as PX4 v1.16 does.

PX4 ``mavlink_receiver.cpp`` (handle_message_set_position_target_local_ned,
..._global_int, ..._set_attitude_target): a set type_mask bit means "ignore"; ignored fields
become NaN; BODY_NED rotates velocity by yaw only and acceleration by the full attitude and
ignores position; other frames are rejected with a STATUSTEXT; a force setpoint with
acceleration is rejected (console only in PX4); a setpoint with nothing in it is dropped.

Decoded setpoints are in the vehicle-local NED / FRD frames; :func:`write_enu` converts one
into a row of the simulator's ENU/FLU ``ControlTarget``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.frames import (
    Quat,
    Vec3,
    enu_from_ned,
    frd_from_flu,
    quat_enu_flu_from_ned_frd,
    rotate,
    swap_ned_enu,
    yaw_enu_from_ned,
)
from sim_bridge.flight.types import ControlTarget

NAN = math.nan
NAN3: Vec3 = (NAN, NAN, NAN)
NAN4: Quat = (NAN, NAN, NAN, NAN)

_X, _Y, _Z = 1, 2, 4
_VX, _VY, _VZ = 8, 16, 32
_AX, _AY, _AZ = 64, 128, 256
_FORCE = 512
_YAW = 1024
_YAW_RATE = 2048

_ATT_ROLL_RATE, _ATT_PITCH_RATE, _ATT_YAW_RATE = 1, 2, 4
_ATT_THRUST = 64
_ATT_ATTITUDE = 128


class SetpointRejectedError(ValueError):
    """A setpoint PX4 would drop; ``statustext`` is what PX4 tells the GCS (None: nothing)."""

    def __init__(self, reason: str, statustext: str | None = None) -> None:
        super().__init__(reason)
        self.statustext = statustext


@dataclass(frozen=True)
class OffboardSetpoint:
    """One accepted setpoint, vehicle-local NED (m, m/s, m/s^2, rad) or FRD attitude.

    ``is_attitude`` selects the attitude fields (``q_ned_frd``, ``rates_frd_rad_s``,
    ``thrust_norm`` 0..1); otherwise the trajectory fields apply. NaN = not requested.
    """

    pos_ned_m: Vec3 = NAN3
    vel_ned_m_s: Vec3 = NAN3
    acc_ned_m_s2: Vec3 = NAN3
    yaw_ned_rad: float = NAN
    yaw_rate_rad_s: float = NAN
    is_attitude: bool = False
    q_ned_frd: Quat = NAN4
    rates_frd_rad_s: Vec3 = NAN3
    thrust_norm: float = NAN
    type_mask: int = 0

    @property
    def requests_position(self) -> bool:
        return not self.is_attitude and not all(math.isnan(v) for v in self.pos_ned_m)

    @property
    def requests_velocity(self) -> bool:
        return not self.is_attitude and not all(math.isnan(v) for v in self.vel_ned_m_s)


def _pick(mask: int, bits: tuple[int, int, int], values: tuple[float, float, float]) -> Vec3:
    return (
        NAN if mask & bits[0] else float(values[0]),
        NAN if mask & bits[1] else float(values[1]),
        NAN if mask & bits[2] else float(values[2]),
    )


def _all_nan(v: Vec3) -> bool:
    return math.isnan(v[0]) and math.isnan(v[1]) and math.isnan(v[2])


def _trajectory(
    mask: int,
    pos: Vec3,
    vel: Vec3,
    acc: Vec3,
    yaw: float,
    yaw_rate: float,
) -> OffboardSetpoint:
    if not _all_nan(acc) and mask & _FORCE:
        raise SetpointRejectedError("force setpoint not supported")
    if _all_nan(pos) and _all_nan(vel) and _all_nan(acc):
        raise SetpointRejectedError("setpoint ignores position, velocity and acceleration")
    return OffboardSetpoint(
        pos_ned_m=pos,
        vel_ned_m_s=vel,
        acc_ned_m_s2=acc,
        yaw_ned_rad=NAN if mask & _YAW else float(yaw),
        yaw_rate_rad_s=NAN if mask & _YAW_RATE else float(yaw_rate),
        type_mask=mask,
    )


def decode_local_ned(
    msg: mavlink.MAVLink_set_position_target_local_ned_message, q_ned_frd_now: Quat
) -> OffboardSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED -> setpoint (frames LOCAL_NED 1 and BODY_NED 8).

    ``q_ned_frd_now`` is the vehicle's current attitude, used to rotate BODY_NED vectors.
    """
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    pos = _pick(mask, (_X, _Y, _Z), (msg.x, msg.y, msg.z))
    vel = _pick(mask, (_VX, _VY, _VZ), (msg.vx, msg.vy, msg.vz))
    acc = _pick(mask, (_AX, _AY, _AZ), (msg.afx, msg.afy, msg.afz))
    if frame == mavlink.MAV_FRAME_LOCAL_NED:
        pass
    elif frame == mavlink.MAV_FRAME_BODY_NED:
        pos = NAN3
        w, x, y, z = q_ned_frd_now
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        c, s = math.cos(yaw), math.sin(yaw)
        vel = (c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2])
        if not _all_nan(acc):
            acc = rotate(q_ned_frd_now, tuple(0.0 if math.isnan(a) else a for a in acc))  # type: ignore[arg-type]
    else:
        raise SetpointRejectedError(
            f"frame {frame} unsupported", f"coordinate frame {frame} unsupported"
        )
    return _trajectory(mask, pos, vel, acc, msg.yaw, msg.yaw_rate)


def decode_global_int(
    msg: mavlink.MAVLink_set_position_target_global_int_message,
    ned_from_global: object,
    home_alt_amsl_m: float | None,
) -> OffboardSetpoint:
    """SET_POSITION_TARGET_GLOBAL_INT -> setpoint in local NED.

    ``ned_from_global(lat_deg, lon_deg, alt_amsl_m) -> (n, e, d)``; frames 5 GLOBAL_INT (alt
    AMSL) and 6 GLOBAL_RELATIVE_ALT_INT (alt above home, needs ``home_alt_amsl_m``); anything
    else (incl. terrain frames, which need terrain data) is dropped.
    """
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame == mavlink.MAV_FRAME_GLOBAL_INT:
        alt_amsl = float(msg.alt)
    elif frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and home_alt_amsl_m is not None:
        alt_amsl = float(msg.alt) + home_alt_amsl_m
    else:
        raise SetpointRejectedError(
            f"frame {frame} unsupported", f"coordinate frame {frame} unsupported"
        )
    pos = NAN3
    if not mask & (_X | _Y | _Z):
        n, e, d = ned_from_global(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt_amsl)  # type: ignore[operator]
        pos = (n, e, d)
    elif (mask & (_X | _Y | _Z)) != (_X | _Y | _Z):
        raise SetpointRejectedError("partial global position not supported")
    vel = _pick(mask, (_VX, _VY, _VZ), (msg.vx, msg.vy, msg.vz))
    acc = _pick(mask, (_AX, _AY, _AZ), (msg.afx, msg.afy, msg.afz))
    return _trajectory(mask, pos, vel, acc, msg.yaw, msg.yaw_rate)


def decode_attitude(msg: mavlink.MAVLink_set_attitude_target_message) -> OffboardSetpoint:
    """SET_ATTITUDE_TARGET -> attitude setpoint (q FRD->NED, body rates FRD, thrust 0..1).

    With the attitude used, body rates are not (PX4 publishes an attitude setpoint); with the
    attitude ignored and any rate used, it is a rate setpoint (ignored rates are 0).
    """
    mask = int(msg.type_mask)
    thrust = NAN if mask & _ATT_THRUST else min(max(float(msg.thrust), 0.0), 1.0)
    if not mask & _ATT_ATTITUDE:
        w, x, y, z = (float(v) for v in msg.q)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if not math.isfinite(norm) or norm < 1e-6:
            raise SetpointRejectedError("invalid attitude quaternion")
        q = (w / norm, x / norm, y / norm, z / norm)
        return OffboardSetpoint(is_attitude=True, q_ned_frd=q, thrust_norm=thrust, type_mask=mask)
    rate_bits = _ATT_ROLL_RATE | _ATT_PITCH_RATE | _ATT_YAW_RATE
    if (mask & rate_bits) != rate_bits:
        rates = (
            0.0 if mask & _ATT_ROLL_RATE else float(msg.body_roll_rate),
            0.0 if mask & _ATT_PITCH_RATE else float(msg.body_pitch_rate),
            0.0 if mask & _ATT_YAW_RATE else float(msg.body_yaw_rate),
        )
        return OffboardSetpoint(
            is_attitude=True, rates_frd_rad_s=rates, thrust_norm=thrust, type_mask=mask
        )
    raise SetpointRejectedError("attitude target ignores attitude and body rates")


def write_enu(
    sp: OffboardSetpoint,
    spawn_enu_m: Vec3,
    target: ControlTarget,
    i: int,
    hold_yaw_ned_rad: float,
) -> None:
    """Write setpoint ``sp`` as row i of the ENU/FLU ``ControlTarget`` (motors_on untouched).

    A trajectory setpoint with neither yaw nor yaw rate holds ``hold_yaw_ned_rad``.
    """
    target.clear(i)
    if sp.is_attitude:
        if not math.isnan(sp.q_ned_frd[0]):
            target.attitude_quat_wxyz[i] = quat_enu_flu_from_ned_frd(sp.q_ned_frd)
        else:
            target.body_rate_rad_s[i] = frd_from_flu(sp.rates_frd_rad_s)
        target.thrust_norm[i] = sp.thrust_norm
        return
    n, e, d = sp.pos_ned_m
    # enu_from_ned keeps NaN per axis: x <- east, y <- north, z <- down.
    target.pos_enu_m[i] = enu_from_ned(spawn_enu_m, (n, e, d))
    target.vel_enu_m_s[i] = swap_ned_enu(sp.vel_ned_m_s)
    target.acc_enu_m_s2[i] = swap_ned_enu(sp.acc_ned_m_s2)
    if not math.isnan(sp.yaw_ned_rad):
        target.yaw_enu_rad[i] = yaw_enu_from_ned(sp.yaw_ned_rad)
    elif not math.isnan(sp.yaw_rate_rad_s):
        target.yaw_rate_rad_s[i] = -sp.yaw_rate_rad_s  # NED +cw about down = ENU -ccw about up
    else:
        target.yaw_enu_rad[i] = yaw_enu_from_ned(hold_yaw_ned_rad)
