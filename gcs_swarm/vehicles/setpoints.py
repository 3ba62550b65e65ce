"""Offboard setpoints: MAVSDK-like value types in the vehicle's NED frame, built from
mission-frame ENU vectors through that vehicle's own `VehicleFrame`, and encoded as
SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET.

type_mask bits set = ignore (PX4 ``mavlink_receiver.cpp``): 0-2 x,y,z; 3-5 vx,vy,vz;
6-8 afx..afz; 9 force; 10 yaw; 11 yaw_rate. The masks are MAVSDK's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.mavlink.codec import PackedMessage, packed_messages, payload_dtype
from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2

from .frames import VehicleFrame, quat_wxyz_from_rotmat

MAV_FRAME_LOCAL_NED = 1
_FLU_FRD = np.array([1.0, -1.0, -1.0])  # column scale: body FLU <-> FRD
MASK_VELOCITY_YAW = 0x09C7  # MAVSDK set_velocity_ned: vx,vy,vz + yaw
MASK_VELOCITY = 0x0DC7  # velocity only (yaw and yaw rate ignored: PX4 keeps its heading)
MASK_POSITION_VELOCITY_YAW = 0x09C0  # MAVSDK set_position_velocity_ned: pos + vel ff + yaw
MASK_POSITION_VELOCITY = 0x0DC0
MASK_POSITION_YAW = 0x09F8  # MAVSDK set_position_ned
MASK_IGNORE_ACCELERATION = 0x01C0  # bits 6-8: afx, afy, afz ignored
ATTITUDE_MASK_IGNORE_RATES = 0x07  # body roll/pitch/yaw rates ignored: attitude + thrust


@dataclass(frozen=True)
class VelocityNedYaw:
    """Velocity in the vehicle's local NED frame, m/s; yaw rad (0 north, + cw), None = keep."""

    north_m_s: float
    east_m_s: float
    down_m_s: float
    yaw_rad: float | None = None


@dataclass(frozen=True)
class PositionVelocityNedYaw:
    """Position target in the vehicle's local NED frame (m) with velocity feed-forward (m/s)."""

    north_m: float
    east_m: float
    down_m: float
    north_m_s: float
    east_m_s: float
    down_m_s: float
    yaw_rad: float | None = None


@dataclass(frozen=True)
class AttitudeThrust:
    """Attitude (quaternion w, x, y, z of body FRD w.r.t. the vehicle's NED) and collective
    thrust 0..1 (along body -z)."""

    quat_wxyz: tuple[float, float, float, float]
    thrust: float


Setpoint = VelocityNedYaw | PositionVelocityNedYaw | AttitudeThrust


def velocity_setpoint(
    frame: VehicleFrame, vel_enu_m_s: ArrayLike, yaw_enu_rad: float | None = None
) -> VelocityNedYaw:
    """A mission-frame ENU velocity (and optional mission-frame yaw) for one vehicle."""
    n, e, d = frame.vec_ned_from_enu(vel_enu_m_s)
    yaw = None if yaw_enu_rad is None else frame.yaw_ned_from_enu(yaw_enu_rad)
    return VelocityNedYaw(float(n), float(e), float(d), yaw)


def position_velocity_setpoint(
    frame: VehicleFrame,
    pos_enu_m: ArrayLike,
    vel_ff_enu_m_s: ArrayLike,
    yaw_enu_rad: float | None = None,
) -> PositionVelocityNedYaw:
    """A mission-frame position target with velocity feed-forward, in the vehicle's NED."""
    pn, pe, pd = frame.pos_ned_from_enu(pos_enu_m)
    vn, ve, vd = frame.vec_ned_from_enu(vel_ff_enu_m_s)
    yaw = None if yaw_enu_rad is None else frame.yaw_ned_from_enu(yaw_enu_rad)
    return PositionVelocityNedYaw(
        float(pn), float(pe), float(pd), float(vn), float(ve), float(vd), yaw
    )


def attitude_setpoint(frame: VehicleFrame, rot_enu_flu: ArrayLike,
                      thrust_norm: float) -> AttitudeThrust:
    """A mission-frame attitude (columns = body FLU axes in ENU) and collective thrust 0..1
    as SET_ATTITUDE_TARGET's quaternion of body FRD w.r.t. the vehicle's NED."""
    q = quat_wxyz_from_rotmat(frame.rot_ned_frd_from_enu_flu(rot_enu_flu))[0]
    if not (np.all(np.isfinite(q)) and math.isfinite(thrust_norm)):
        raise ValueError(f"non-finite attitude setpoint {q}, {thrust_norm}")
    return AttitudeThrust((float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                          float(min(max(thrust_norm, 0.0), 1.0)))


def attitude_setpoints(frames: list[VehicleFrame], rot_enu_flu: NDArray[np.float64],
                       thrust_norm: NDArray[np.float64]) -> list[AttitudeThrust]:
    """`attitude_setpoint` for many vehicles at once: attitudes (N, 3, 3) and thrusts (N,),
    row k in ``frames[k]``'s NED (one batched conversion: the attitude loop's hot path)."""
    rot_enu_from_ned = np.array([f.rot_enu_from_ned for f in frames])
    rot_ned_frd = np.matmul(rot_enu_from_ned.transpose(0, 2, 1), rot_enu_flu) * _FLU_FRD
    quats = quat_wxyz_from_rotmat(rot_ned_frd)
    thrust = np.clip(thrust_norm, 0.0, 1.0)
    if not (np.all(np.isfinite(quats)) and np.all(np.isfinite(thrust))):
        raise ValueError("non-finite attitude setpoint")
    return [AttitudeThrust((q[0], q[1], q[2], q[3]), t)
            for q, t in zip(quats.tolist(), thrust.tolist(), strict=True)]


def encode_setpoint(
    sp: Setpoint, target_system: int, target_component: int, time_boot_ms: int
) -> MAVLinkMessage:
    """The MAVLink message for a setpoint (``time_boot_ms``: the sender's ms since boot)."""
    t_ms = int(time_boot_ms) & 0xFFFFFFFF
    if isinstance(sp, AttitudeThrust):
        return mavlink2.MAVLink_set_attitude_target_message(
            t_ms,
            target_system,
            target_component,
            ATTITUDE_MASK_IGNORE_RATES,
            list(sp.quat_wxyz),
            0.0,
            0.0,
            0.0,
            min(max(float(sp.thrust), 0.0), 1.0),  # not np.clip: ~10x its cost on a scalar
        )
    yaw = 0.0 if sp.yaw_rad is None else sp.yaw_rad
    if isinstance(sp, VelocityNedYaw):
        mask = MASK_VELOCITY if sp.yaw_rad is None else MASK_VELOCITY_YAW
        pos = (0.0, 0.0, 0.0)
        vel = (sp.north_m_s, sp.east_m_s, sp.down_m_s)
    else:
        mask = MASK_POSITION_VELOCITY if sp.yaw_rad is None else MASK_POSITION_VELOCITY_YAW
        pos = (sp.north_m, sp.east_m, sp.down_m)
        vel = (sp.north_m_s, sp.east_m_s, sp.down_m_s)
    if not all(math.isfinite(v) for v in (*pos, *vel, yaw)):
        raise ValueError(f"non-finite setpoint {sp}")
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        t_ms,
        target_system,
        target_component,
        MAV_FRAME_LOCAL_NED,
        mask,
        *pos,
        *vel,
        0.0,
        0.0,
        0.0,
        yaw,
        0.0,
    )


_POSITION_TARGET = mavlink2.MAVLink_set_position_target_local_ned_message
_POSITION_TARGET_ROW = payload_dtype(_POSITION_TARGET)


def encode_ned_batch(
    target_systems: list[int],
    target_component: int,
    time_boot_ms: int,
    vel_ned_m_s: NDArray[np.float64],
    pos_ned_m: NDArray[np.float64] | None,
    yaw_ned_rad: list[float] | None = None,
    acc_ned_m_s2: NDArray[np.float64] | None = None,
) -> list[PackedMessage]:
    """SET_POSITION_TARGET_LOCAL_NED for many vehicles at once (the control tick's hot path):
    rows of ``vel_ned_m_s`` (N, 3) and, for position targets, ``pos_ned_m`` (N, 3) (rows with
    NaN position: velocity only), each already in its vehicle's NED; ``yaw_ned_rad`` (N,) each
    vehicle's heading (0 north, + cw; None: left to the vehicle); ``acc_ned_m_s2`` (N, 3) an
    acceleration feed-forward of every row (a position row then has MAVSDK's
    set_position_velocity_acceleration mask; None: none). The payloads are packed as one
    numpy array (float32 fields rounded as struct packs them: the bytes of the pymavlink
    messages of the same values). ValueError for a non-finite velocity, yaw or acceleration."""
    if not np.all(np.isfinite(vel_ned_m_s)):
        raise ValueError("non-finite velocity setpoint")
    rows = np.zeros(len(target_systems), _POSITION_TARGET_ROW)
    rows["time_boot_ms"] = int(time_boot_ms) & 0xFFFFFFFF
    rows["target_system"] = target_systems
    rows["target_component"] = target_component
    rows["coordinate_frame"] = MAV_FRAME_LOCAL_NED
    vel = np.asarray(vel_ned_m_s, dtype=np.float64).reshape(-1, 3)
    rows["vx"], rows["vy"], rows["vz"] = vel[:, 0], vel[:, 1], vel[:, 2]
    mask_v, mask_pv = ((MASK_VELOCITY, MASK_POSITION_VELOCITY) if yaw_ned_rad is None
                       else (MASK_VELOCITY_YAW, MASK_POSITION_VELOCITY_YAW))
    if yaw_ned_rad is not None:
        yaw = np.asarray(yaw_ned_rad, dtype=np.float64)
        if not np.all(np.isfinite(yaw)):
            raise ValueError("non-finite yaw setpoint")
        rows["yaw"] = yaw
    n = len(target_systems)
    target = np.zeros(n, dtype=bool)
    if pos_ned_m is not None:
        pos = np.asarray(pos_ned_m, dtype=np.float64).reshape(-1, 3)
        target = ~np.isnan(pos[:, 0])
        pos = np.where(target[:, None], pos, 0.0)  # velocity only: x, y, z zero
        rows["x"], rows["y"], rows["z"] = pos[:, 0], pos[:, 1], pos[:, 2]
    mask = np.where(target, mask_pv, mask_v)
    if acc_ned_m_s2 is not None:
        acc = np.asarray(acc_ned_m_s2, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(acc)):
            raise ValueError("non-finite acceleration setpoint")
        rows["afx"], rows["afy"], rows["afz"] = acc[:, 0], acc[:, 1], acc[:, 2]
        mask = mask & ~MASK_IGNORE_ACCELERATION
    rows["type_mask"] = mask
    return packed_messages(_POSITION_TARGET, rows)
