"""Mission frame (local ENU about the mission origin) <-> one vehicle's local NED frame.

A vehicle's LOCAL_POSITION_NED is relative to its own EKF origin (GPS_GLOBAL_ORIGIN) in PX4's
map projection (`gcs_swarm.map_projection`: azimuthal equidistant on a sphere, z = minus the
altitude above the origin's); the mission frame is a WGS-84 tangent plane (pymap3d). The map
vehicle NED -> geodetic -> mission ENU is used in its affine form about the vehicle's origin:

    p_enu = J @ p_ned + t

with t the vehicle origin in mission ENU and J the map's Jacobian there (central differences of
the exact map): the WGS-84 rotation NED -> ENU times the ratio of the ellipsoid's radii to the
projection sphere's (east about 1.003 at mid latitudes). The neglected second-order terms are
below |p|^2 / R: 1.6 mm at 100 m from the origin, 0.16 m at 1 km (tested against the exact
map); a tangent-plane NED (no sphere) would be off by 0.3 m at 100 m east. Computed once per
vehicle origin, so per-message conversion is one 3x3 matrix product; velocities use J alone.
Attitudes and headings use the pure rotation R (directions, not lengths).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.map_projection import LocalGeodetic, origin_of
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


#: central-difference step of the Jacobian, m (truncation ~ step^2 / R^2, rounding ~ 1e-12)
_JACOBIAN_STEP_M = 10.0


def exact_enu_from_ned(vehicle_origin: Origin, mission_origin: Origin,
                       pos_ned_m: ArrayLike) -> FloatArray:
    """Mission ENU (N, 3) of vehicle-NED points (N, 3) by the exact map: PX4's projection to
    geodetic, then WGS-84 to the mission's tangent plane (what `VehicleFrame` linearises)."""
    geo = LocalGeodetic(vehicle_origin.lat_deg, vehicle_origin.lon_deg, vehicle_origin.alt_m)
    lla = np.array([geo.geodetic_from_ned(*p) for p in np.asarray(pos_ned_m, float).reshape(-1, 3)])
    e, n, u = pymap3d.geodetic2enu(lla[:, 0], lla[:, 1], lla[:, 2], mission_origin.lat_deg,
                                   mission_origin.lon_deg, mission_origin.alt_m)
    return np.stack([e, n, u], axis=1)


@dataclass(frozen=True)
class VehicleFrame:
    """The constant transform between one vehicle's local NED frame and the mission ENU frame.

    ``enu_from_ned`` (3, 3): J, positions and velocities; ``ned_from_enu``: its inverse;
    ``rot_enu_from_ned`` (3, 3): the rotation alone, for attitudes and headings;
    ``origin_enu_m`` (3,): the vehicle's NED origin in mission ENU.
    """

    vehicle_origin: Origin
    mission_origin: Origin
    rot_enu_from_ned: FloatArray
    enu_from_ned: FloatArray
    ned_from_enu: FloatArray
    origin_enu_m: FloatArray

    @classmethod
    def between(cls, vehicle_origin: Origin, mission_origin: Origin) -> VehicleFrame:
        """The transform for a vehicle whose NED origin is ``vehicle_origin`` (WGS-84)."""
        rot = _ned_to_enu_rotation(vehicle_origin, mission_origin)
        h = _JACOBIAN_STEP_M
        steps = np.vstack([np.zeros(3), h * np.eye(3), -h * np.eye(3)])
        f = exact_enu_from_ned(vehicle_origin, mission_origin, steps)
        origin = f[0]
        jac = (f[1:4] - f[4:7]).T / (2.0 * h)  # column k: d ENU / d NED_k
        inv = np.asarray(np.linalg.inv(jac), dtype=np.float64)
        for a in (rot, jac, inv, origin):
            a.setflags(write=False)
        return cls(vehicle_origin, mission_origin, rot, jac, inv, origin)

    def pos_enu_from_ned(self, pos_ned_m: ArrayLike) -> FloatArray:
        """Mission-frame ENU metres of vehicle-NED positions, shape (3,) or (N, 3)."""
        p = np.asarray(pos_ned_m, dtype=float)
        return np.asarray(p @ self.enu_from_ned.T + self.origin_enu_m)

    def pos_ned_from_enu(self, pos_enu_m: ArrayLike) -> FloatArray:
        """Vehicle-NED metres of mission-frame ENU positions, shape (3,) or (N, 3)."""
        p = np.asarray(pos_enu_m, dtype=float)
        return np.asarray((p - self.origin_enu_m) @ self.ned_from_enu.T)

    def vec_enu_from_ned(self, vec_ned: ArrayLike) -> FloatArray:
        """A free vector (velocity, acceleration) from vehicle NED to mission ENU."""
        return np.asarray(np.asarray(vec_ned, dtype=float) @ self.enu_from_ned.T)

    def vec_ned_from_enu(self, vec_enu: ArrayLike) -> FloatArray:
        """A free vector from mission ENU to vehicle NED."""
        return np.asarray(np.asarray(vec_enu, dtype=float) @ self.ned_from_enu.T)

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
        d = np.array([np.cos(yaw_enu_rad), np.sin(yaw_enu_rad), 0.0]) @ self.rot_enu_from_ned
        return float(np.arctan2(d[1], d[0]))

    def yaw_enu_from_ned(self, yaw_ned_rad: float) -> float:
        """Inverse of `yaw_ned_from_enu`."""
        d = self.rot_enu_from_ned @ np.array([np.cos(yaw_ned_rad), np.sin(yaw_ned_rad), 0.0])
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
    """The NED origin of a vehicle that reported HOME_POSITION only: the point from which PX4's
    projection puts home's geodetic position at home's local NED coordinates (x, y, z)."""
    x, y, z = (float(v) for v in np.asarray(home_ned_m, dtype=float))
    lat, lon, alt = origin_of(home_lat_deg, home_lon_deg, home_alt_m, (x, y, z))
    return Origin(float(lat), float(lon), float(alt))
