"""Region motion F(t): static, along the normal, waypoints, rotation, shape change, sweeps."""

import numpy as np
import pytest

from gcs_swarm.coverage.motion import (
    Rotating,
    ShapeChange,
    StaticRegion,
    TrapezoidProfile,
    WaypointPath,
    normal_translation,
)
from gcs_swarm.coverage.sweep import SweepMotion, section_at
from gcs_swarm.errors import GeometryError
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.domain import Box, ExtrudedPolygon, SweepTask, frozen_array

SQUARE = PlanarRegion([[0, 0, 2], [8, 0, 2], [8, 2, 2], [0, 2, 2]])


def paper_volume(start=10.0, end=60.0, speed=1.5):
    boxes = (
        Box(frozen_array([10, 0, 0]), frozen_array([60, 10, 5])),
        Box(frozen_array([10, 0, 5]), frozen_array([60, 2.5, 10])),
        Box(frozen_array([10, 7.5, 5]), frozen_array([60, 10, 10])),
    )
    return SweepTask(volume=boxes, axis="x", speed_m_s=speed, start_m=start, end_m=end)


def test_static_region_never_moves():
    m = StaticRegion(SQUARE)
    assert m.region_at(100.0) is SQUARE
    np.testing.assert_array_equal(m.velocity_of(3.0, np.zeros((4, 3))), 0.0)


def test_trapezoid_profile_reaches_cruise_and_stops():
    prof = TrapezoidProfile(10.0, 2.0, 1.0)
    assert prof.duration_s == pytest.approx(2 * 2.0 + (10.0 - 4.0) / 2.0)
    assert prof.at(prof.duration_s) == pytest.approx((10.0, 0.0))
    assert prof.at(3.0)[1] == pytest.approx(2.0)
    short = TrapezoidProfile(1.0, 2.0, 1.0)  # triangular
    assert short.at(short.duration_s)[0] == pytest.approx(1.0)
    assert max(short.at(t)[1] for t in np.linspace(0, short.duration_s, 101)) <= 1.0 + 1e-9


def test_waypoint_path_speed_and_acceleration_are_bounded():
    wps = np.array([[0, 0, 2], [0, 38, 2], [8, 38, 2], [8, 0, 2]], dtype=float)
    path = WaypointPath(SQUARE, wps, speed_m_s=1.0, max_accel_m_s2=0.5)
    ts = np.arange(0.0, path.end_s + 1.0, 0.05)
    vel = np.array([path.velocity_of(t, np.zeros((1, 3)))[0] for t in ts])
    speed = np.linalg.norm(vel, axis=1)
    assert speed.max() <= 1.0 + 1e-9
    acc = np.linalg.norm(np.diff(vel, axis=0), axis=1) / 0.05
    assert acc.max() <= 0.5 + 1e-6
    # displacement after the end equals the last waypoint minus the first
    np.testing.assert_allclose(
        path.region_at(path.end_s + 5).vertices_m - SQUARE.vertices_m, [[8, 0, 0]] * 4, atol=1e-9
    )
    # the region passes through the middle waypoint at the first turn time
    t_turn = path.turn_times_s[0]
    np.testing.assert_allclose(path.region_at(t_turn).vertices_m[0], [0, 38, 2], atol=1e-9)
    assert speed[np.searchsorted(ts, t_turn)] < 0.05


def test_normal_translation_moves_along_a3():
    barrier = PlanarRegion([[10, 0, 0], [10, 10, 0], [10, 10, 10], [10, 0, 10]])
    m = normal_translation(barrier, 1.5, 6.0)
    assert m.end_s == pytest.approx(4.0)
    moved = m.region_at(10.0).vertices_m - barrier.vertices_m
    np.testing.assert_allclose(np.abs(moved), [[6, 0, 0]] * 4, atol=1e-9)
    v = m.velocity_of(1.0, np.zeros((2, 3)))
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.5)


def test_rotation_tilts_about_pivot_with_rigid_body_velocity():
    m = Rotating(StaticRegion(SQUARE), axis=np.array([1.0, 0, 0]),
                 pivot_m=np.array([0.0, 0, 2]), rate_rad_s=0.1, angle_rad=np.pi / 6, t0_s=1.0)
    assert m.region_at(0.5) is SQUARE
    tilted = m.region_at(100.0)
    assert abs(abs(tilted.normal @ np.array([0, 0, 1.0])) - np.cos(np.pi / 6)) < 1e-9
    v = m.velocity_of(2.0, np.array([[0.0, 2.0, 2.0]]))
    np.testing.assert_allclose(v[0], [0, 0, 0.2], atol=1e-12)
    assert m.end_s == pytest.approx(1.0 + (np.pi / 6) / 0.1)


def test_shape_change_blends_vertices():
    narrow = SQUARE.vertices_m * np.array([0.5, 1, 1])
    m = ShapeChange(SQUARE.vertices_m, narrow, 2.0, 6.0)
    np.testing.assert_allclose(m.region_at(4.0).area_m2, (8 * 0.75) * 2)
    assert m.max_speed_m_s == pytest.approx(1.0)
    v = m.velocity_of(3.0, m.region_at(3.0).vertices_m)
    np.testing.assert_allclose(v[1], [-1.0, 0, 0], atol=1e-6)


def test_sweep_cross_section_is_the_paper_u_shape():
    task = paper_volume()
    sec = section_at(task, 10.0)
    assert sec.area == pytest.approx(10 * 5 + 2.5 * 5 * 2)
    motion = SweepMotion(task)
    assert motion.end_s == pytest.approx(50 / 1.5)
    f0 = motion.region_at(0.0)
    np.testing.assert_allclose(f0.vertices_m[:, 0], 10.0)
    assert f0.area_m2 == pytest.approx(75.0)
    f10 = motion.region_at(10.0)
    np.testing.assert_allclose(f10.vertices_m[:, 0], 25.0)
    np.testing.assert_allclose(motion.velocity_of(5.0, np.zeros((3, 3))), [[1.5, 0, 0]] * 3)
    np.testing.assert_array_equal(motion.velocity_of(40.0, np.zeros((1, 3))), 0.0)
    np.testing.assert_allclose(motion.region_at(1e3).vertices_m[:, 0], 60.0)


def test_sweep_samples_fill_the_volume():
    motion = SweepMotion(paper_volume())
    pts = motion.sample_volume(0.5)
    assert len(pts) * 0.5**3 == pytest.approx(50 * 75, rel=1e-9)


def test_split_cross_section_is_rejected():
    task = SweepTask(
        volume=(
            Box(frozen_array([0, 0, 0]), frozen_array([10, 2, 2])),
            ExtrudedPolygon(frozen_array([[5, 0], [7, 0], [7, 2], [5, 2]]), 0.0, 10.0),
        ),
        axis="x", speed_m_s=1.0, start_m=0.0, end_m=10.0,
    )
    with pytest.raises(GeometryError, match="split into 2 parts"):
        SweepMotion(task).region_at(0.0)
