"""Geodetic position of a vehicle from its local NED position (WGS-84, via pymap3d).

pymap3d's ``ned2geodetic`` costs about 100 us per scalar call, too much for GLOBAL_POSITION_INT
at 50 Hz on 1000 vehicles. So each vehicle samples pymap3d once, at construction, on a small
stencil around its origin, and keeps the second-order Taylor model of (lat, lon, alt) in
(n, e, d). The truncation error grows with the cube of the distance: below 0.1 mm within 1 km of
the origin and about 3 cm at 10 km (tested against pymap3d). The inverse map, needed only for
the occasional global-frame command, calls pymap3d directly.
"""

from __future__ import annotations

import numpy as np
import pymap3d

#: Stencil step of the finite differences, m.
_STEP_M = 200.0


class LocalGeodetic:
    """Local NED (m, origin at the vehicle's EKF origin) <-> geodetic (deg, deg, m AMSL)."""

    def __init__(self, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m: float) -> None:
        self.origin_lat_deg = float(origin_lat_deg)
        self.origin_lon_deg = float(origin_lon_deg)
        self.origin_alt_m = float(origin_alt_m)
        h = _STEP_M
        offsets = [np.zeros(3)]
        for k in range(3):
            for s in (1.0, -1.0):
                e = np.zeros(3)
                e[k] = s * h
                offsets.append(e)
        pairs = [(0, 1), (0, 2), (1, 2)]
        for k, m in pairs:
            for sk, sm in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                e = np.zeros(3)
                e[k] = sk * h
                e[m] = sm * h
                offsets.append(e)
        pts = np.array(offsets)
        lat, lon, alt = pymap3d.ned2geodetic(
            pts[:, 0], pts[:, 1], pts[:, 2], self.origin_lat_deg, self.origin_lon_deg,
            self.origin_alt_m,
        )
        values = np.stack([np.asarray(lat), np.asarray(lon), np.asarray(alt)], axis=1)  # (19, 3)
        f0 = values[0]
        grad = np.zeros((3, 3))  # [output, input]
        hess = np.zeros((3, 3, 3))  # [output, input, input]
        for k in range(3):
            fp, fm = values[1 + 2 * k], values[2 + 2 * k]
            grad[:, k] = (fp - fm) / (2.0 * h)
            hess[:, k, k] = (fp + fm - 2.0 * f0) / (h * h)
        base = 7
        for idx, (k, m) in enumerate(pairs):
            fpp, fpm, fmp, fmm = values[base + 4 * idx : base + 4 * idx + 4]
            mixed = (fpp - fpm - fmp + fmm) / (4.0 * h * h)
            hess[:, k, m] = mixed
            hess[:, m, k] = mixed
        # Flatten into plain floats for fast scalar evaluation.
        self._f0 = tuple(float(v) for v in f0)
        self._grad = tuple(tuple(float(v) for v in row) for row in grad)
        # 0.5 * H coefficients for nn, ee, dd, ne, nd, ed terms.
        self._quad = tuple(
            (
                0.5 * float(hm[0, 0]),
                0.5 * float(hm[1, 1]),
                0.5 * float(hm[2, 2]),
                float(hm[0, 1]),
                float(hm[0, 2]),
                float(hm[1, 2]),
            )
            for hm in hess
        )

    def geodetic_from_ned(self, n_m: float, e_m: float, d_m: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a local NED point."""
        out = []
        for j in range(3):
            g = self._grad[j]
            q = self._quad[j]
            out.append(
                self._f0[j]
                + g[0] * n_m + g[1] * e_m + g[2] * d_m
                + q[0] * n_m * n_m + q[1] * e_m * e_m + q[2] * d_m * d_m
                + q[3] * n_m * e_m + q[4] * n_m * d_m + q[5] * e_m * d_m
            )
        return out[0], out[1], out[2]

    def ned_from_geodetic(
        self, lat_deg: float, lon_deg: float, alt_m: float
    ) -> tuple[float, float, float]:
        """Local NED (m) of a geodetic point (exact, pymap3d)."""
        n, e, d = pymap3d.geodetic2ned(
            lat_deg, lon_deg, alt_m, self.origin_lat_deg, self.origin_lon_deg, self.origin_alt_m
        )
        return float(n), float(e), float(d)
