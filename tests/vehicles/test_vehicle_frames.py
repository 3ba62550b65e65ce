"""Mission ENU <-> per-vehicle NED through each vehicle's own geodetic origin."""

from __future__ import annotations

import numpy as np
import pymap3d
import pyproj
import pytest
from vehicle_wire import px4_metres_per_metre

from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.frames import VehicleFrame, origin_from_home

MISSION = Origin(47.397742, 8.545594, 488.0)
# two vehicles spawned 30 m apart with different ground heights
ORIGIN_A = Origin(47.397742, 8.545994, 488.5)
ORIGIN_B = Origin(47.398012, 8.545594, 487.2)


#: PX4's projection sphere (CONSTANTS_RADIUS_OF_EARTH), m
PX4_RADIUS_M = 6_371_000.0


def _reference_enu(frame_origin: Origin, ned: np.ndarray) -> np.ndarray:
    """What PX4 means by a local NED point, in the mission frame, by other libraries: PROJ's
    azimuthal equidistant projection on PX4's sphere (x north, y east; z = minus the altitude
    above the origin), then pymap3d's WGS-84 tangent plane."""
    aeqd = pyproj.Proj(f"+proj=aeqd +R={PX4_RADIUS_M} +lat_0={frame_origin.lat_deg} "
                       f"+lon_0={frame_origin.lon_deg} +units=m")
    lon, lat = aeqd(ned[1], ned[0], inverse=True)
    return np.array(pymap3d.geodetic2enu(lat, lon, frame_origin.alt_m - ned[2], MISSION.lat_deg,
                                         MISSION.lon_deg, MISSION.alt_m))


@pytest.mark.parametrize("origin", [ORIGIN_A, ORIGIN_B])
@pytest.mark.parametrize("reach_m", [100.0, 1000.0])
def test_affine_map_follows_px4_projection_to_second_order(origin: Origin,
                                                           reach_m: float) -> None:
    """Within reach_m of the vehicle's origin the affine map is PX4's projection + WGS-84 up
    to its second-order terms, each below |p|^2 / R (the projection's and the altitude
    surface's curvature): 1.6 mm at 100 m, 0.16 m at 1 km."""
    frame = VehicleFrame.between(origin, MISSION)
    rng = np.random.default_rng(1)
    for ned in rng.uniform(-reach_m, reach_m, size=(20, 3)) * [1, 1, 0.1]:
        bound_m = float(ned @ ned) / PX4_RADIUS_M
        err_m = np.linalg.norm(frame.pos_enu_from_ned(ned) - _reference_enu(origin, ned))
        assert err_m <= bound_m, (ned, err_m)
    # a WGS-84 tangent-plane NED (no sphere) would put a point 100 m east 0.3 m off
    east = np.array([0.0, 100.0, 0.0])
    lat, lon, alt = pymap3d.ned2geodetic(*east, origin.lat_deg, origin.lon_deg, origin.alt_m)
    tangent = np.array(pymap3d.geodetic2enu(lat, lon, alt, MISSION.lat_deg, MISSION.lon_deg,
                                            MISSION.alt_m))
    assert np.linalg.norm(tangent - _reference_enu(origin, east)) > 0.25


def test_same_mission_point_maps_to_different_local_ned_per_vehicle_and_back() -> None:
    fa = VehicleFrame.between(ORIGIN_A, MISSION)
    fb = VehicleFrame.between(ORIGIN_B, MISSION)
    target_enu = np.array([10.0, 20.0, 5.0])
    ned_a = fa.pos_ned_from_enu(target_enu)
    ned_b = fb.pos_ned_from_enu(target_enu)
    # A's origin is ~30 m east of the mission origin, B's ~30 m north: their NED differ
    assert ned_a[1] == pytest.approx(10.0 - 30.1, abs=0.3)
    assert ned_b[0] == pytest.approx(20.0 - 30.0, abs=0.3)
    assert ned_a[2] == pytest.approx(-(5.0 - 0.5), abs=0.01)
    assert ned_b[2] == pytest.approx(-(5.0 + 0.8), abs=0.01)
    assert np.linalg.norm(ned_a - ned_b) > 40.0
    assert np.allclose(fa.pos_enu_from_ned(ned_a), target_enu, atol=1e-9)
    assert np.allclose(fb.pos_enu_from_ned(ned_b), target_enu, atol=1e-9)
    # batches of points too
    pts = np.array([[0.0, 0.0, 0.0], [32.0, 40.0, 2.0]])
    assert np.allclose(fa.pos_enu_from_ned(fa.pos_ned_from_enu(pts)), pts, atol=1e-9)


def test_velocity_rotates_without_offset_and_yaw_conventions() -> None:
    frame = VehicleFrame.between(ORIGIN_A, MISSION)
    vel_ned = frame.vec_ned_from_enu([1.0, 0.0, 0.5])  # east and up
    # PX4's sphere is 0.3 % smaller than the ellipsoid's east radius here: 1 m/s east in the
    # mission frame is 0.997 m/s of PX4's local y
    _, east = px4_metres_per_metre(ORIGIN_A.lat_deg, ORIGIN_A.alt_m)
    assert vel_ned == pytest.approx([0.0, east, -0.5], abs=1e-5)
    # a velocity maps as a difference of positions does (no offset)
    assert vel_ned == pytest.approx(frame.pos_ned_from_enu([1.0, 0.0, 0.5])
                                    - frame.pos_ned_from_enu([0.0, 0.0, 0.0]), abs=1e-9)
    assert frame.yaw_ned_from_enu(0.0) == pytest.approx(np.pi / 2, abs=1e-4)  # east
    assert frame.yaw_ned_from_enu(np.pi / 2) == pytest.approx(0.0, abs=1e-4)  # north
    assert frame.yaw_enu_from_ned(frame.yaw_ned_from_enu(0.3)) == pytest.approx(0.3)


@pytest.mark.parametrize("home_ned", [[3.0, -4.0, -0.2], [400.0, -900.0, -30.0]])
def test_origin_from_home_undoes_homes_local_offset(home_ned: list[float]) -> None:
    """HOME_POSITION's geodetic point and its local NED give back the EKF origin PX4 used."""
    frame = VehicleFrame.between(ORIGIN_A, MISSION)
    aeqd = pyproj.Proj(f"+proj=aeqd +R={PX4_RADIUS_M} +lat_0={ORIGIN_A.lat_deg} "
                       f"+lon_0={ORIGIN_A.lon_deg} +units=m")
    lon, lat = aeqd(home_ned[1], home_ned[0], inverse=True)
    derived = origin_from_home(lat, lon, ORIGIN_A.alt_m - home_ned[2], home_ned)
    assert derived.lat_deg == pytest.approx(ORIGIN_A.lat_deg, abs=1e-9)  # ~0.1 mm
    assert derived.lon_deg == pytest.approx(ORIGIN_A.lon_deg, abs=1e-9)
    assert derived.alt_m == pytest.approx(ORIGIN_A.alt_m, abs=1e-9)
    derived_frame = VehicleFrame.between(derived, MISSION)
    pt = np.array([50.0, -20.0, -10.0])
    assert np.allclose(derived_frame.pos_enu_from_ned(pt), frame.pos_enu_from_ned(pt), atol=1e-3)
