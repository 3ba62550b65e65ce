"""Mission frame (local ENU about the mission origin) <-> one vehicle's local NED frame.

A vehicle's LOCAL_POSITION_NED is relative to its own EKF origin (GPS_GLOBAL_ORIGIN). The map
vehicle NED -> geodetic -> mission ENU goes through ECEF twice and is therefore exactly affine:

    p_enu = R @ p_ned + t

with R the rotation vehicle-NED -> ECEF -> mission-ENU and t the vehicle origin in mission ENU.
Both are computed once per vehicle origin with pymap3d (WGS-84), so per-message conversion is
one 3x3 matrix product; velocities use R alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.mission.domain import Origin

FloatArray = NDArray[np.float64]
#: right-multiplying by diag(1, -1, -1) flips body y and z: FLU <-> FRD (as a column scale)
_FLU_FRD = np.array([1.0, -1.0, -1.0])


def _ned_to_enu_rotation(vehicle: Origin, mission: Origin) -> FloatArray:
    """Columns: the vehicle's N, E, D unit vectors expressed in mission ENU."""
    cols = []
    for east, north, up in ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)):
        u, v, w = pymap3d.enu2uvw(east, north, up, vehicle.lat_deg, vehicle.lon_deg)
        cols.append(pymap3d.uvw2enu(u, v, w, mission.lat_deg, mission.lon_deg))
    return np.array(cols, dtype=float).T


@dataclass(frozen=True)
class VehicleFrame:
    """The constant transform between one vehicle's local NED frame and the mission ENU frame.

    ``rot_enu_from_ned`` (3, 3), ``origin_enu_m`` (3,): the vehicle's NED origin in mission ENU.
    """

    vehicle_origin: Origin
    mission_origin: Origin
    rot_enu_from_ned: FloatArray
    origin_enu_m: FloatArray

    @classmethod
    def between(cls, vehicle_origin: Origin, mission_origin: Origin) -> VehicleFrame:
        """The transform for a vehicle whose NED origin is ``vehicle_origin`` (WGS-84)."""
        rot = _ned_to_enu_rotation(vehicle_origin, mission_origin)
        e, n, u = pymap3d.geodetic2enu(
            vehicle_origin.lat_deg,
            vehicle_origin.lon_deg,
            vehicle_origin.alt_m,
            mission_origin.lat_deg,
            mission_origin.lon_deg,
            mission_origin.alt_m,
        )
        origin = np.array([e, n, u], dtype=float)
        rot.setflags(write=False)
        origin.setflags(write=False)
        return cls(vehicle_origin, mission_origin, rot, origin)

    def pos_enu_from_ned(self, pos_ned_m: ArrayLike) -> FloatArray:
        """Mission-frame ENU metres of vehicle-NED positions, shape (3,) or (N, 3)."""
        p = np.asarray(pos_ned_m, dtype=float)
        return np.asarray(p @ self.rot_enu_from_ned.T + self.origin_enu_m)

    def pos_ned_from_enu(self, pos_enu_m: ArrayLike) -> FloatArray:
        """Vehicle-NED metres of mission-frame ENU positions, shape (3,) or (N, 3)."""
        p = np.asarray(pos_enu_m, dtype=float)
        return np.asarray((p - self.origin_enu_m) @ self.rot_enu_from_ned)

    def vec_enu_from_ned(self, vec_ned: ArrayLike) -> FloatArray:
        """Rotate a free vector (velocity, acceleration) from vehicle NED to mission ENU."""
        return np.asarray(np.asarray(vec_ned, dtype=float) @ self.rot_enu_from_ned.T)

    def vec_ned_from_enu(self, vec_enu: ArrayLike) -> FloatArray:
        """Rotate a free vector from mission ENU to vehicle NED."""
        return np.asarray(np.asarray(vec_enu, dtype=float) @ self.rot_enu_from_ned)

    def rot_ned_frd_from_enu_flu(self, rot_enu_flu: ArrayLike) -> FloatArray:
        """A body attitude (columns = body FLU axes in mission ENU, shape (3, 3) or (N, 3, 3))
        as the vehicle's (columns = body FRD axes in its NED): M^T R diag(1, -1, -1)."""
        r = np.asarray(rot_enu_flu, dtype=float)
        return np.asarray(np.matmul(self.rot_enu_from_ned.T, r) * _FLU_FRD)

    def rot_enu_flu_from_ned_frd(self, rot_ned_frd: ArrayLike) -> FloatArray:
        """Inverse of `rot_ned_frd_from_enu_flu`: M R diag(1, -1, -1)."""
        r = np.asarray(rot_ned_frd, dtype=float)
        return np.asarray(np.matmul(self.rot_enu_from_ned, r) * _FLU_FRD)

    def yaw_ned_from_enu(self, yaw_enu_rad: float) -> float:
        """Heading in the vehicle's NED (0 north, + clockwise) of a mission-frame yaw
        (0 east, + counter-clockwise), rad in (-pi, pi]."""
        d = self.vec_ned_from_enu([np.cos(yaw_enu_rad), np.sin(yaw_enu_rad), 0.0])
        return float(np.arctan2(d[1], d[0]))

    def yaw_enu_from_ned(self, yaw_ned_rad: float) -> float:
        """Inverse of `yaw_ned_from_enu`."""
        d = self.vec_enu_from_ned([np.cos(yaw_ned_rad), np.sin(yaw_ned_rad), 0.0])
        return float(np.arctan2(d[1], d[0]))


def quat_wxyz_from_rotmat(rot: ArrayLike) -> FloatArray:
    """Unit quaternions (N, 4) w, x, y, z (w >= 0) of rotation matrices (N, 3, 3).

    Vectorised Shepperd's method: per row, the branch with the largest pivot of
    (trace, m00, m11, m22), which keeps the division well conditioned."""
    r = np.asarray(rot, dtype=float).reshape(-1, 3, 3)
    m00, m11, m22 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    tr = m00 + m11 + m22
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s01, s02, s12 = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    branch = np.argmax(np.stack([tr, m00, m11, m22], axis=1), axis=1)
    pivot = np.choose(branch, [1.0 + tr, 1.0 + m00 - m11 - m22, 1.0 + m11 - m00 - m22,
                               1.0 + m22 - m00 - m11])
    s = 2.0 * np.sqrt(np.maximum(pivot, 1e-300))
    quarter = 0.25 * s
    q = np.empty((len(r), 4))
    # rows of (w, x, y, z) per branch: the pivot's component is s/4, the others over s
    cols = [(quarter, d21 / s, d02 / s, d10 / s), (d21 / s, quarter, s01 / s, s02 / s),
            (d02 / s, s01 / s, quarter, s12 / s), (d10 / s, s02 / s, s12 / s, quarter)]
    for c in range(4):
        q[:, c] = np.choose(branch, [cols[b][c] for b in range(4)])
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return np.asarray(q / np.linalg.norm(q, axis=1, keepdims=True))


def rotmat_from_quat_wxyz(quat_wxyz: ArrayLike) -> FloatArray:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) w, x, y, z (normalised here)."""
    q = np.asarray(quat_wxyz, dtype=float).reshape(-1, 4)
    q = q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-12)
    w, x, y, z = q.T
    out = np.empty((len(q), 3, 3))
    out[:, 0, 0] = 1 - 2 * (y * y + z * z)
    out[:, 0, 1] = 2 * (x * y - w * z)
    out[:, 0, 2] = 2 * (x * z + w * y)
    out[:, 1, 0] = 2 * (x * y + w * z)
    out[:, 1, 1] = 1 - 2 * (x * x + z * z)
    out[:, 1, 2] = 2 * (y * z - w * x)
    out[:, 2, 0] = 2 * (x * z - w * y)
    out[:, 2, 1] = 2 * (y * z + w * x)
    out[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def origin_from_home(
    home_lat_deg: float, home_lon_deg: float, home_alt_m: float, home_ned_m: ArrayLike
) -> Origin:
    """The NED origin of a vehicle that reported HOME_POSITION only: home's geodetic position
    shifted back by home's local NED coordinates (x, y, z)."""
    x, y, z = (float(v) for v in np.asarray(home_ned_m, dtype=float))
    lat, lon, alt = pymap3d.ned2geodetic(-x, -y, -z, home_lat_deg, home_lon_deg, home_alt_m)
    return Origin(float(lat), float(lon), float(alt))
