"""What a flown or simulated survey must show (issue 5 acceptance), from its trajectory.csv:
ground coverage of the field minus exclusions, the widest uncovered gap, and no vehicle over a
keep-out once the team has joined F(0). Shared by the simulate and fly tests."""

from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy import ndimage
from shapely.geometry import MultiPoint, Polygon

from gcs_swarm.coverage.coverage import square_covered_mask
from gcs_swarm.mission.domain import SurveyTask
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.files import read_trajectory
from gcs_swarm.output.metrics import survey_coverage_fraction
from gcs_swarm.survey.mission_plan import plan_for_mission
from gcs_swarm.survey.planner import CENTRE_CLEARANCE_M, KEEP_OUT_MARGIN_M, SurveyPlan

EXAMPLES = Path(__file__).parents[1] / "missions" / "examples"
GRID_M = 0.1


def with_failure(name: str, tmp_path: Path, vehicle: int, kill_at_s: float) -> Path:
    """A copy of an example mission (and its field files) with one vehicle killed."""
    shutil.copytree(EXAMPLES / "fields", tmp_path / "fields")
    text = (EXAMPLES / f"{name}.yaml").read_text()
    assert "\nfailures:" not in text
    text = text.replace("\nend_action:", f"\nfailures:\n  - {{vehicle: {vehicle}, kill_at: "
                                          f"{kill_at_s}}}\nend_action:")
    # (the narrower team needs longer for the rest: the deadline moves with the re-plan)
    path = tmp_path / f"{name}-loss.yaml"
    path.write_text(text)
    return path


def widest_gap_m(task: SurveyTask, sensor_pos_m: np.ndarray, heading_deg: float = 0.0) -> float:
    """Width (m) of the widest uncovered patch of the field minus its headland and the
    exclusions: the diameter of the largest disc of uncovered 0.1 m grid points (0 when
    everything is seen); the square footprint turned to the compass ``heading_deg``. (The
    headland, ``headland`` m along the field's edge, is ground the mission leaves out.)"""
    ground = shapely.Polygon(task.field_m)
    if task.headland_m > 0:
        ground = ground.buffer(-task.headland_m, join_style="mitre")
    for zone in task.exclusions_m:
        ground = ground.difference(shapely.Polygon(zone))
    x0, y0, x1, y1 = ground.bounds
    xs, ys = np.meshgrid(np.arange(x0, x1, GRID_M), np.arange(y0, y1, GRID_M))
    inside = shapely.contains_xy(ground, xs, ys)
    pts = np.column_stack([xs[inside], ys[inside]])
    seen = square_covered_mask(pts, sensor_pos_m, task.footprint_width_m / 2,
                               -np.radians(heading_deg))
    gap = np.zeros_like(inside)
    gap[inside] = ~seen
    if not gap.any():
        return 0.0
    return float(2.0 * ndimage.distance_transform_edt(gap).max() * GRID_M)


def keep_out_of(task: SurveyTask) -> shapely.Geometry:
    zones = [shapely.Polygon(z) for z in task.exclusions_m]
    for obs in task.obstacles:
        outline = np.asarray(obs.outline_m, dtype=float)
        shape = shapely.Point(outline[0]) if len(outline) < 3 else shapely.Polygon(outline)
        zones.append(shape.buffer(obs.inflate_m))
    return shapely.union_all(zones)


def check_survey_flight(mission_path: Path, out: Path, summary: dict,
                        altitude_tol_m: float | None = None) -> dict:
    """Asserts coverage >= 99.5 % (as summary.json says) and no sample over a keep-out after
    the join; returns the coverage and the widest gap (m). ``altitude_tol_m``: count only
    samples within that of the survey altitude (the camera footprint is for that height)."""
    mission = load_mission(mission_path)
    task = mission.task
    assert isinstance(task, SurveyTask)
    t, vehicle, pos, _ = read_trajectory(out / "trajectory.csv")
    if altitude_tol_m is not None:
        keep = np.abs(pos[:, 2] - task.altitude_m) <= altitude_tol_m
        t, vehicle, pos = t[keep], vehicle[keep], pos[keep]
    # fly commands one heading (the lane heading) and says so; simulate flies none: north-up
    heading_deg = summary.get("headings_deg", [0.0])
    assert len(heading_deg) == 1
    coverage = survey_coverage_fraction(task, pos, heading_deg[0])
    assert coverage >= 0.995
    assert summary["coverage_fraction"] == pytest.approx(coverage, abs=1e-6)
    # after the join (F(0) reached: the vehicles are inside F(0)'s outline, at altitude),
    # no sample over a keep-out
    f0 = shapely.Polygon(plan_for_mission(mission).region0.vertices_m[:, :2])
    joined_at = min(t[(vehicle == v) & shapely.contains_xy(f0.buffer(0.5), pos[:, 0],
                                                           pos[:, 1])].min()
                    for v in np.unique(vehicle))
    after = t >= joined_at
    over = shapely.contains_xy(keep_out_of(task), pos[after, 0], pos[after, 1])
    assert not over.any(), pos[after][over][:5]
    return {"coverage": coverage, "gap_m": widest_gap_m(task, pos, heading_deg[0])}


# --- the exact sweep check, independent of the planner (issue 16: coverage is a constraint) --
# F is a (swath) x (footprint / 2) rectangle turned to the lane heading, moved in straight
# segments between the path's waypoints, so the ground it sweeps is the union over segments
# of the convex hull of its two end rectangles. The planner's stated width tolerance (1 cm,
# issue 16: a cell up to 1 cm higher than k swaths still gets k lanes) is granted: F is swept
# 1 cm wider.

WIDTH_TOL_M = 0.01  # issue 16: "widths measured with a tolerance (e.g. 1 cm)"


def swept(plan: SurveyPlan) -> shapely.Geometry:
    """Ground swept by F's rectangle (1 cm wider) along the plan's path (ENU)."""
    h = math.radians(plan.heading_deg)
    along = np.array([math.sin(h), math.cos(h)]) * plan.depth_m / 2.0
    across = np.array([math.cos(h), -math.sin(h)]) * (plan.swath_width_m + WIDTH_TOL_M) / 2.0

    def rect(c: np.ndarray) -> list[np.ndarray]:
        return [c - along - across, c - along + across, c + along + across, c + along - across]

    path = plan.path_m[:, :2]
    pieces = [Polygon(rect(path[0]))]
    pieces += [MultiPoint(rect(a) + rect(b)).convex_hull for a, b in itertools.pairwise(path)]
    return shapely.union_all(pieces)


def ground_of(task: SurveyTask) -> shapely.Geometry:
    """The field minus the exclusions, which the planner states it keeps 0.5 m clear of (its
    keep-out margin plus F's centre clearance), corners mitred and bevelled at 0.75 m."""
    ground = Polygon(task.field_m)
    if task.exclusions_m:
        zones = shapely.union_all([Polygon(z) for z in task.exclusions_m])
        ground = ground.difference(zones.buffer(KEEP_OUT_MARGIN_M + CENTRE_CLEARANCE_M,
                                                join_style="mitre", mitre_limit=1.5))
    return ground


def unswept_fraction(plan: SurveyPlan, task: SurveyTask) -> float:
    ground = ground_of(task)
    return float(ground.difference(swept(plan)).area / ground.area)
