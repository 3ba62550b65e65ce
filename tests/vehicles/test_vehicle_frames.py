"""Mission ENU <-> per-vehicle NED through each vehicle's own geodetic origin."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.frames import VehicleFrame, origin_from_home

MISSION = Origin(47.397742, 8.545594, 488.0)
# two vehicles spawned 30 m apart with different ground heights
ORIGIN_A = Origin(47.397742, 8.545994, 488.5)
ORIGIN_B = Origin(47.398012, 8.545594, 487.2)


def _reference_enu(frame_origin: Origin, ned: np.ndarray) -> np.ndarray:
    lat, lon, alt = pymap3d.ned2geodetic(*ned, frame_origin.lat_deg, frame_origin.lon_deg,
                                         frame_origin.alt_m)
    return np.array(pymap3d.geodetic2enu(lat, lon, alt, MISSION.lat_deg, MISSION.lon_deg,
                                         MISSION.alt_m))


@pytest.mark.parametrize("origin", [ORIGIN_A, ORIGIN_B])
def test_precomputed_affine_map_matches_geodesy_per_point(origin: Origin) -> None:
    frame = VehicleFrame.between(origin, MISSION)
    rng = np.random.default_rng(1)
    for ned in rng.uniform(-500.0, 500.0, size=(20, 3)):
        assert np.allclose(frame.pos_enu_from_ned(ned), _reference_enu(origin, ned), atol=1e-6)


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
    assert vel_ned == pytest.approx([0.0, 1.0, -0.5], abs=1e-4)
    assert frame.yaw_ned_from_enu(0.0) == pytest.approx(np.pi / 2, abs=1e-4)  # east
    assert frame.yaw_ned_from_enu(np.pi / 2) == pytest.approx(0.0, abs=1e-4)  # north
    assert frame.yaw_enu_from_ned(frame.yaw_ned_from_enu(0.3)) == pytest.approx(0.3)


def test_origin_from_home_undoes_homes_local_offset() -> None:
    home_ned = np.array([3.0, -4.0, -0.2])
    frame = VehicleFrame.between(ORIGIN_A, MISSION)
    lat, lon, alt = pymap3d.ned2geodetic(*home_ned, ORIGIN_A.lat_deg, ORIGIN_A.lon_deg,
                                         ORIGIN_A.alt_m)
    derived = origin_from_home(lat, lon, alt, home_ned)
    derived_frame = VehicleFrame.between(derived, MISSION)
    pt = np.array([50.0, -20.0, -10.0])
    assert np.allclose(derived_frame.pos_enu_from_ned(pt), frame.pos_enu_from_ned(pt), atol=1e-3)
