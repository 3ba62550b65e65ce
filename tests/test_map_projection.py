"""PX4's map projection (gcs_swarm.map_projection) against PROJ's azimuthal equidistant
projection on PX4's sphere: the same definition, implemented independently."""

from __future__ import annotations

import numpy as np
import pyproj
import pytest

from gcs_swarm.map_projection import EARTH_RADIUS_M, LocalGeodetic, MapProjection, origin_of

ORIGINS = [(47.397742, 8.545594), (-33.9, 151.2), (69.6, 18.9), (0.0, -179.99)]


def _aeqd(lat0: float, lon0: float) -> pyproj.Proj:
    return pyproj.Proj(f"+proj=aeqd +R={EARTH_RADIUS_M} +lat_0={lat0} +lon_0={lon0} +units=m")


@pytest.mark.parametrize("ref", ORIGINS)
def test_project_and_reproject_are_projs_aeqd_on_px4s_sphere(ref: tuple[float, float]) -> None:
    proj, oracle = MapProjection(*ref), _aeqd(*ref)
    rng = np.random.default_rng(7)
    for x_m, y_m in rng.uniform(-20_000.0, 20_000.0, size=(50, 2)):
        lon, lat = oracle(y_m, x_m, inverse=True)  # PROJ: (east, north); PX4: x north, y east
        got_lat, got_lon = proj.reproject(x_m, y_m)
        # 1e-9 deg is 0.1 mm: both evaluate the same closed-form spherical formulas
        assert got_lat == pytest.approx(lat, abs=1e-9)
        assert (got_lon - lon + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
        back = proj.project(got_lat, got_lon)
        assert back == pytest.approx((x_m, y_m), abs=1e-6)
    assert proj.reproject(0.0, 0.0) == ref and proj.project(*ref) == (0.0, 0.0)


def test_local_z_is_minus_the_altitude_above_the_origin() -> None:
    geo = LocalGeodetic(47.397742, 8.545594, 488.0)
    lat, lon, alt = geo.geodetic_from_ned(100.0, -50.0, -12.5)
    assert alt == pytest.approx(500.5)
    assert geo.ned_from_geodetic(lat, lon, alt) == pytest.approx((100.0, -50.0, -12.5), abs=1e-6)


@pytest.mark.parametrize("ned", [(0.0, 0.0, 0.0), (3.0, -4.0, -0.2), (4000.0, -9000.0, -30.0)])
def test_origin_of_inverts_the_projection(ned: tuple[float, float, float]) -> None:
    geo = LocalGeodetic(47.397742, 8.545594, 488.0)
    lat, lon, alt = geo.geodetic_from_ned(*ned)
    o_lat, o_lon, o_alt = origin_of(lat, lon, alt, ned)
    assert (o_lat, o_lon) == pytest.approx((47.397742, 8.545594), abs=1e-10)  # ~0.01 mm
    assert o_alt == pytest.approx(488.0)
