"""Frame conversions between the simulator's world ENU/FLU and MAVLink's vehicle-local NED/FRD.

Scalar (plain float) functions: they run per vehicle per tick, where numpy's per-call overhead
on 3-vectors costs more than the arithmetic.

Conventions:
- world ENU: x east, y north, z up; vehicle-local NED: x north, y east, z down, origin at the
  vehicle's spawn point ``spawn_enu_m``; so ``enu = spawn + (e, n, -d)``.
- body FLU (simulator) vs body FRD (MAVLink): ``frd = (x, -y, -z)`` of ``flu``.
- quaternions are scalar-first ``(w, x, y, z)`` and rotate body vectors into the world frame.
- yaw: ENU yaw 0 = east, counter-clockwise; NED yaw 0 = north, clockwise;
  ``yaw_enu = pi/2 - yaw_ned``.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_H = math.sqrt(0.5)
#: Rotation ENU -> NED (pi about (1, 1, 0)/sqrt 2), as a quaternion; it is its own inverse.
_Q_NED_ENU: Quat = (0.0, _H, _H, 0.0)
#: Rotation FRD -> FLU (pi about x); its own inverse up to sign.
_Q_FLU_FRD: Quat = (0.0, 1.0, 0.0, 0.0)


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def ned_from_enu(spawn_enu_m: Vec3, pos_enu_m: Vec3) -> Vec3:
    """World ENU position (m) -> vehicle-local NED (m) relative to the spawn point."""
    return (
        pos_enu_m[1] - spawn_enu_m[1],
        pos_enu_m[0] - spawn_enu_m[0],
        spawn_enu_m[2] - pos_enu_m[2],
    )


def enu_from_ned(spawn_enu_m: Vec3, pos_ned_m: Vec3) -> Vec3:
    """Vehicle-local NED position (m) -> world ENU (m)."""
    return (
        spawn_enu_m[0] + pos_ned_m[1],
        spawn_enu_m[1] + pos_ned_m[0],
        spawn_enu_m[2] - pos_ned_m[2],
    )


def swap_ned_enu(vec: Vec3) -> Vec3:
    """Free vector (velocity, acceleration) NED <-> ENU; the map is its own inverse."""
    return (vec[1], vec[0], -vec[2])


def yaw_enu_from_ned(yaw_ned_rad: float) -> float:
    """NED heading (0 north, clockwise) -> ENU yaw (0 east, counter-clockwise), wrapped."""
    return wrap_pi(math.pi / 2.0 - yaw_ned_rad)


def yaw_ned_from_enu(yaw_enu_rad: float) -> float:
    """ENU yaw -> NED heading, wrapped; the same formula as the forward map."""
    return wrap_pi(math.pi / 2.0 - yaw_enu_rad)


def frd_from_flu(vec: Vec3) -> Vec3:
    """Body vector FLU <-> FRD (p, -q, -r); its own inverse."""
    return (vec[0], -vec[1], -vec[2])


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b (scalar first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _canonical(q: Quat) -> Quat:
    """Unit quaternion with w >= 0 (q and -q are the same rotation)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if n == 0.0:
        raise ValueError("zero quaternion")
    s = 1.0 / n if q[0] >= 0.0 else -1.0 / n
    return (q[0] * s, q[1] * s, q[2] * s, q[3] * s)


def quat_ned_frd_from_enu_flu(q_enu_flu: Quat) -> Quat:
    """Attitude FLU body -> ENU world, as FRD body -> NED world (both scalar first)."""
    return _canonical(quat_mul(quat_mul(_Q_NED_ENU, q_enu_flu), _Q_FLU_FRD))


def quat_enu_flu_from_ned_frd(q_ned_frd: Quat) -> Quat:
    """Attitude FRD body -> NED world, as FLU body -> ENU world (both scalar first)."""
    return _canonical(quat_mul(quat_mul(_Q_NED_ENU, q_ned_frd), _Q_FLU_FRD))


def euler_from_quat(q: Quat) -> Vec3:
    """(roll, pitch, yaw) in rad, ZYX convention, of a scalar-first unit quaternion."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sinp = 2.0 * (w * y - z * x)
    pitch = math.copysign(math.pi / 2.0, sinp) if abs(sinp) >= 1.0 else math.asin(sinp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_yaw(yaw_rad: float) -> Quat:
    """Level attitude with the given yaw about the frame's z axis."""
    return (math.cos(yaw_rad / 2.0), 0.0, 0.0, math.sin(yaw_rad / 2.0))


def rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate vector v by the unit quaternion q (body -> world)."""
    w, x, y, z = q
    # v' = v + 2w (u x v) + 2 u x (u x v), with u = (x, y, z)
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (
        v[0] + w * tx + (y * tz - z * ty),
        v[1] + w * ty + (z * tx - x * tz),
        v[2] + w * tz + (x * ty - y * tx),
    )
