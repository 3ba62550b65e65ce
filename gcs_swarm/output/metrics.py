"""Run metrics shared by `simulate` and `fly`: coverage, separation, speed, CVT error."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gcs_swarm.coverage.coverage import (
    covered_mask,
    ground_samples,
    region_samples,
    square_covered_mask,
)
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.coverage.sweep import SweepMotion
from gcs_swarm.mission.domain import BarrierTask, Mission, PathTask, SurveyTask, SweepTask

FloatArray = NDArray[np.float64]

COVERAGE_SPACING_M = 0.25


@dataclass(frozen=True)
class Track:
    """Logged trajectories: t_s (T,), pos_m / vel_m_s (T, N, 3), alive (T, N); column k is
    the vehicle with MAVLink system id ``sys_ids[k]`` (empty: 1..N, as `simulate` numbers)."""

    t_s: FloatArray
    pos_m: FloatArray
    vel_m_s: FloatArray
    alive: NDArray[np.bool_]
    sys_ids: tuple[int, ...] = ()
    #: what vel_m_s is: "command" (the kinematic simulation: p' = u_i exactly) or
    #: "telemetry" (a flight: the vehicles' measured velocity, not the control input)
    vel_source: str = "command"
    #: (T,) the heading commanded at each tick, mission ENU rad (0 east); None: north-up
    #: (the kinematic simulation has no yaw). A square camera footprint turns with it.
    yaw_enu_rad: FloatArray | None = None

    def footprint_angle_rad(self) -> FloatArray:
        """(T,) each tick's footprint rotation from north-up, rad counter-clockwise."""
        if self.yaw_enu_rad is None:
            return np.zeros(len(self.t_s))
        return np.asarray(self.yaw_enu_rad, dtype=float) - np.pi / 2

    @property
    def system_ids(self) -> list[int]:
        """Column k's system id, for every column."""
        return list(self.sys_ids) if self.sys_ids else list(range(1, self.pos_m.shape[1] + 1))

    def live_points(self) -> FloatArray:
        """All positions of live vehicles over the run, (K, 3)."""
        return self.pos_m[self.alive]


def min_separation_m(track: Track) -> float:
    """Smallest distance between two live vehicles over the run (inf for < 2 vehicles)."""
    best = np.inf
    for pos, alive in zip(track.pos_m, track.alive, strict=True):
        pts = pos[alive]
        if len(pts) < 2:
            continue
        d, _ = cKDTree(pts).query(pts, k=2)
        best = min(best, float(d[:, 1].min()))
    return best


def max_speed_m_s(track: Track) -> float:
    """Largest speed of a live vehicle over the run."""
    speeds = np.linalg.norm(track.vel_m_s, axis=2)[track.alive]
    return float(speeds.max()) if speeds.size else 0.0


def coverage_fraction(mission: Mission, motion: RegionMotion, track: Track) -> float:
    """Fraction of the task's target covered by the sensors over the run.

    barrier: area of B within r_s of the final live positions; sweep: volume of S within r_s
    of any live position along the way; path: the ground field (or F(t)'s ground trace)
    within the square camera footprint (or r_s) of any live position.
    """
    r_s = mission.vehicles.sensing_range_m
    task = mission.task
    if isinstance(task, BarrierTask):
        targets = region_samples(motion.region_at(float(track.t_s[-1])), COVERAGE_SPACING_M)
        final = track.pos_m[-1][track.alive[-1]]
        return float(covered_mask(targets, final, r_s).mean())
    if isinstance(task, SweepTask):
        assert isinstance(motion, SweepMotion)
        targets = motion.sample_volume(COVERAGE_SPACING_M * 2)
        return float(covered_mask(targets, track.live_points(), r_s).mean())
    if isinstance(task, SurveyTask):
        return survey_coverage_fraction(task, track)
    assert isinstance(task, PathTask)
    footprint = mission.vehicles.footprint_width_m
    if task.field_m is not None:
        targets = ground_samples(task.field_m, COVERAGE_SPACING_M)
        if footprint is not None:
            return float(square_footprint_covered(targets, track, footprint / 2).mean())
        return float(covered_mask(targets, track.live_points()[:, :2], r_s).mean())
    every = max(1, len(track.t_s) // 50)
    targets = np.concatenate(
        [region_samples(motion.region_at(float(t)), 0.5) for t in track.t_s[::every]]
    )
    return float(covered_mask(targets, track.live_points(), r_s).mean())


def square_footprint_covered(targets_xy: FloatArray, track: Track,
                             half_width_m: float) -> NDArray[np.bool_]:
    """(K,) bool: ground targets inside the square camera footprint of some live sample, each
    footprint turned with the heading commanded at its tick (`Track.footprint_angle_rad`)."""
    covered = np.zeros(len(targets_xy), dtype=bool)
    angle = np.broadcast_to(track.footprint_angle_rad()[:, None], track.alive.shape)[track.alive]
    points = track.live_points()
    for a in np.unique(angle):
        covered |= square_covered_mask(targets_xy, points[angle == a], half_width_m, float(a))
    return covered


def survey_coverage_fraction(task: SurveyTask, track: Track | FloatArray,
                             heading_deg: float = 0.0) -> float:
    """Fraction of the field (minus exclusion zones) seen by some camera footprint.

    The footprint is a square of the camera's ground width centred under the vehicle and
    turned with the heading commanded (`square_footprint_covered`); for sensor positions
    (K, 3) alone, ``heading_deg`` (compass) is that heading.
    """
    targets = ground_samples(task.field_m, COVERAGE_SPACING_M)
    for zone in task.exclusions_m:
        targets = targets[~shapely.contains_xy(shapely.Polygon(zone), targets[:, 0], targets[:, 1])]
    half = task.footprint_width_m / 2
    if not isinstance(track, Track):
        return float(square_covered_mask(targets, track, half, -np.radians(heading_deg)).mean())
    return float(square_footprint_covered(targets, track, half).mean())


def cvt_error_m(pos_m: FloatArray, centroid_m: FloatArray) -> float:
    """Mean |C_Vi - p_i| over the vehicles given (NaN rows ignored)."""
    err = np.linalg.norm(centroid_m - pos_m, axis=1)
    err = err[np.isfinite(err)]
    return float(err.mean()) if err.size else float("nan")
