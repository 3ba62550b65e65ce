"""Survey planner: lanes, turns, F(t) and re-planning on fields with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from gcs_swarm.mission.domain import Obstacle, SurveyTask
from gcs_swarm.survey.cells import LaneTally, TrackFrame, cell_lanes, decompose, tally_lanes
from gcs_swarm.survey.planner import (
    SurveyPlan,
    covered_by,
    lane_coverage,
    plan_survey,
    replan_remaining,
    target_region,
)
from gcs_swarm.survey.routing import Router
from gcs_swarm.task_motion import motion_for


def survey(field, footprint_m, overlap=0.0, **kw) -> SurveyTask:
    kw.setdefault("altitude_m", 2.0)
    kw.setdefault("speed_m_s", 1.0)
    return SurveyTask(field_m=np.array(field, float), footprint_width_m=footprint_m,
                      side_overlap=overlap, **kw)


RECT_32_40 = [[0, 0], [32, 0], [32, 40], [0, 40]]
L_FIELD = [[0, 0], [60, 0], [60, 30], [30, 30], [30, 60], [0, 60]]


def uncovered_m2(plan: SurveyPlan) -> float:
    return float(plan.target.difference(lane_coverage(plan)).area)


# Fields2Cover, boustrophedon route, Dubins turns r = 2 m (measured, issue 5)
def test_rectangle_matches_or_beats_fields2cover() -> None:
    plan = plan_survey(survey(RECT_32_40, 8.0), 1)  # swath 8 m, heading auto
    assert plan.lane_count == 4  # F2C: 4 swaths
    assert plan.turn_count == 3  # F2C: 3 turns
    assert plan.path_length_m <= 190.85 * 1.05  # F2C: 190.85 m
    assert plan.heading_deg == pytest.approx(0.0)  # lanes along the 40 m side
    assert plan.path_length_m == pytest.approx(4 * 36.0 + 3 * 8.0)  # lanes inset by depth/2
    assert uncovered_m2(plan) < 1e-6


def test_l_field_matches_or_beats_fields2cover() -> None:
    plan = plan_survey(survey(L_FIELD, 10.0), 1)  # swath 10 m, fewest swaths
    assert plan.lane_count == 6  # F2C: 6 swaths
    assert plan.turn_count == 5
    assert plan.swath_length_m <= 270.0 * 1.05  # F2C: 270 m of swath
    assert plan.swath_length_m == pytest.approx(3 * 55.0 + 3 * 25.0)
    assert plan.path_length_m == pytest.approx(240.0 + 5 * 10.0)
    assert uncovered_m2(plan) < 1e-6


def paper_task(**kw) -> SurveyTask:
    # 3 vehicles x 4 m footprint x (1 - 1/3) = the paper's 8 m wide F(0)
    return survey(RECT_32_40, 4.0, 1.0 / 3.0, max_accel_m_s2=0.5, **kw)


@pytest.mark.parametrize("heading", [0.0, None])
def test_paper_section_8_3_pattern(heading) -> None:
    plan = plan_survey(paper_task(lane_heading_deg=heading), 3)
    assert plan.lane_count == 4
    assert plan.swath_width_m == pytest.approx(8.0)
    # F(0) = [0, 8] x [0, 2] at z = 2, the paper's initial sweeping plane
    verts = plan.region0.vertices_m
    assert verts[:, :2].min(axis=0) == pytest.approx([0.0, 0.0])
    assert verts[:, :2].max(axis=0) == pytest.approx([8.0, 2.0])
    assert verts[:, 2] == pytest.approx(np.full(4, 2.0))
    # 38 m lanes (40 + 2 s at 0.5 m/s^2), 8 m steps (8 + 2 s): a 50 s period
    turns = plan.motion.turn_times_s
    assert turns == pytest.approx([40, 50, 90, 100, 140, 150], abs=1e-6)
    # the paper's times include ~15 s of take-off: U-turn middles at 60, 110, 160 s
    middles = 0.5 * (turns[0::2] + turns[1::2]) + 15.0
    assert middles == pytest.approx([60, 110, 160], abs=1.0)
    assert plan.duration_s == pytest.approx(190.0)
    assert uncovered_m2(plan) < 1e-6


def test_motion_for_survey_uses_the_planner() -> None:
    motion = motion_for(paper_task(lane_heading_deg=0.0), 3)
    assert motion.end_s == pytest.approx(190.0)
    assert motion.region_at(45.0).vertices_m[:, 0].min() == pytest.approx(4.0)  # mid-step
    with pytest.raises(ValueError, match="n_vehicles"):
        motion_for(paper_task())


U_FIELD = [[0, 0], [50, 0], [50, 45], [35, 45], [35, 15], [15, 15], [15, 45], [0, 45]]
POND = np.array([[5, 20], [11, 20], [11, 33], [5, 33]], float)  # in the left arm, off-grid
POLE = Obstacle(np.array([[42.0, 30.0]]), height_m=8.0, inflate_m=2.5)


def u_task(**kw) -> SurveyTask:
    return survey(U_FIELD, 3.0, 0.2, exclusions_m=(POND,), obstacles=(POLE,), **kw)


@pytest.mark.parametrize("heading", [0.0, 90.0, 33.0])
def test_non_convex_field_with_exclusion_fully_covered_and_safe(heading) -> None:
    task = u_task(lane_heading_deg=heading)
    plan = plan_survey(task, 3)
    w = plan.swath_width_m
    assert w == pytest.approx(3 * 3.0 * 0.8)
    field = Polygon(U_FIELD)
    keep_out = Polygon(POND).union(Point(42, 30).buffer(2.5))
    # lanes may run past a slanted edge, F's centre by at most a footprint (F is clipped to
    # the field, so the vehicles stay over it)
    near_field = field.buffer(3.0 + 1e-6, join_style="mitre")
    for lane in plan.lanes:
        seg = LineString(lane) if np.linalg.norm(lane[1] - lane[0]) > 0 else Point(lane[0])
        assert near_field.covers(seg)
        assert seg.intersection(keep_out).length < 1e-6
        assert not keep_out.buffer(-1e-6).contains(Point(lane[0]))
    path = LineString(plan.path_m[:, :2])
    assert near_field.covers(path)  # turns and transits stay over the field
    assert path.intersection(keep_out.buffer(-1e-6)).length < 1e-6
    if heading in (0.0, 90.0):  # edges parallel to the lanes: exact coverage, except
        # beside the round keep-out of the pole (rectangles cannot fill its curved edge)
        gaps = plan.target.difference(lane_coverage(plan))
        assert gaps.area < 0.002 * plan.target.area
        assert gaps.difference(Point(42, 30).buffer(2.5 + w / 2)).area < 1e-6
    # sample check: every target point is within w/2 across-track of a lane's swath
    h = math.radians(plan.heading_deg)
    along, across = np.array([math.sin(h), math.cos(h)]), np.array([math.cos(h), -math.sin(h)])
    target = target_region(task)
    rng = np.random.default_rng(1)
    pts = rng.uniform([0, 0], [50, 45], size=(4000, 2))
    pts = np.array([p for p in pts if target.contains(Point(p))])
    near = np.zeros(len(pts), bool)
    for a, b in plan.lanes:
        s = (pts - a) @ along
        lo, hi = sorted([0.0, float((b - a) @ along)])
        near |= (np.abs((pts - a) @ across) <= w / 2 + 1e-9) & (s >= lo - plan.depth_m / 2) & (
            s <= hi + plan.depth_m / 2)
    frac = near.mean()
    # lanes alone (without the ground swept in turns) near the round keep-out: 99.7 %;
    # edges slanted to the lanes leave corner triangles F cannot reach inside the field
    assert frac >= (0.99 if heading in (0.0, 90.0) else 0.94)
    # issue 16: coverage is a constraint at every heading (33 degrees left 2.7 % before);
    # 1e-6 of the area is the bound
    assert plan.gap_free
    assert uncovered_m2(plan) <= 1e-6 * plan.target.area


def test_auto_heading_fewest_turns_on_thin_rotated_rectangle() -> None:
    h = math.radians(30.0)
    along, across = np.array([math.sin(h), math.cos(h)]), np.array([math.cos(h), -math.sin(h)])
    corners = [np.zeros(2), 100 * along, 100 * along + 20 * across, 20 * across]
    plan = plan_survey(survey(np.array(corners) + np.array([500.0, -200.0]), 10.0), 1)
    assert plan.heading_deg == pytest.approx(30.0, abs=1e-6)
    assert plan.lane_count == 2
    assert plan.turn_count == 1
    fixed = plan_survey(survey(np.array(corners), 10.0, lane_heading_deg=120.0), 1)
    assert fixed.turn_count > 5 * plan.turn_count


@pytest.mark.parametrize(("task", "progress_s"), [(paper_task(), 70.0), (u_task(), 120.0)])
def test_replan_after_losing_a_vehicle_keeps_coverage_complete(task, progress_s) -> None:
    plan = plan_survey(task, 3)
    new = replan_remaining(plan, progress_s, 2)
    assert new.swath_width_m == pytest.approx(plan.swath_width_m * 2 / 3)
    assert new.start_s == progress_s
    assert new.path_motion.region_at(progress_s).vertices_m.mean(axis=0) == pytest.approx(
        plan.path_motion.region_at(progress_s).vertices_m.mean(axis=0))
    done = covered_by(plan, progress_s)
    assert 0.0 < done.intersection(plan.target).area < plan.target.area
    both = done.union(lane_coverage(new))
    exact = task.lane_heading_deg is not None or plan.heading_deg in (0.0, 90.0)
    missing = plan.target.difference(both).area
    assert missing < (1e-3 if exact else 0.01 * plan.target.area)
    assert new.duration_s > 0
    assert new.motion.end_s > plan.motion.end_s  # the narrower team needs longer


def random_field(rng: np.random.Generator) -> Polygon:
    """A star-shaped, non-convex field (~40 m across) less round and square keep-outs."""
    ang = 2 * np.pi * (np.arange(11) + rng.uniform(-0.3, 0.3, 11)) / 11
    radius = rng.uniform(18.0, 45.0, 11)
    field = Polygon(np.column_stack([radius * np.cos(ang), radius * np.sin(ang)]))
    for _ in range(int(rng.integers(1, 4))):
        c = rng.uniform(-15.0, 15.0, 2)
        if rng.random() < 0.5:
            zone = Point(c).buffer(rng.uniform(1.0, 5.0), quad_segs=int(rng.integers(2, 9)))
        else:
            zone = Polygon(c + rng.uniform(-6.0, 6.0, (4, 2))).convex_hull
        field = field.difference(zone.buffer(0.5, quad_segs=4))
    return field


def exact_tally(region, swath_m: float, depth_m: float) -> tuple[int, float]:
    lanes = [cell_lanes(c, swath_m, depth_m) for c in decompose(region)]
    return (sum(len(c) for c in lanes),
            sum(float(np.linalg.norm(lane[1] - lane[0])) for c in lanes for lane in c))


def test_lane_tally_agrees_with_decompose_on_random_fields_with_holes() -> None:
    rng = np.random.default_rng(7)
    sure = 0
    for _ in range(30):
        field = random_field(rng)
        swath, depth = rng.uniform(3.0, 15.0), rng.uniform(0.5, 4.0)
        region = TrackFrame(rng.uniform(0.0, 180.0)).to_track(field)
        tally = tally_lanes(region, swath, depth)
        if not tally.sure:  # the caller then asks decompose
            continue
        sure += 1
        count, length = exact_tally(region, swath, depth)
        assert tally.count == count
        assert abs(tally.swath_m - length) <= tally.tol_m < 1e-3
    assert sure >= 25  # the sweep vouches for nearly every heading, or it saves nothing


@pytest.mark.parametrize("heading", [0.0, 33.0, 90.0, 135.0])
def test_lane_tally_agrees_with_decompose_on_the_u_field(heading) -> None:
    # integer vertices: at 0 and 90 degrees the pond's corners sit exactly on the cut lines
    target = target_region(u_task())
    region = TrackFrame(heading).to_track(target)
    tally = tally_lanes(region, 7.2, 1.5)
    count, length = exact_tally(region, 7.2, 1.5)
    assert tally.sure
    assert tally.count == count
    assert tally.swath_m == pytest.approx(length, abs=tally.tol_m)


def test_lane_tally_of_nothing_and_of_split_fields() -> None:
    assert tally_lanes(Polygon(), 5.0, 1.0) == LaneTally(0, 0.0, 0.0, True)
    # a strip across the field cuts it in two: two cells, each with its own lanes
    field = Polygon(RECT_32_40).difference(Polygon([[-1, 18], [33, 18], [33, 22], [-1, 22]]))
    tally = tally_lanes(field, 8.0, 2.0)  # taken as a track frame: y (across) 0-18 and 22-40
    count, length = exact_tally(field, 8.0, 2.0)
    assert (tally.count, tally.sure) == (count, True) == (6, True)  # ceil(18 / 8) = 3 each
    assert tally.swath_m == pytest.approx(length, abs=1e-6)


def test_router_goes_around_a_hole_and_remembers_its_paths() -> None:
    region = Polygon([[0, 0], [10, 0], [10, 10], [0, 10]]).difference(
        Polygon([[3, 3], [7, 3], [7, 7], [3, 7]]))
    router = Router(region)
    path = router.path(np.array([1.0, 5.0]), np.array([9.0, 5.0]))
    assert LineString(path).length == pytest.approx(4.0 + 2 * math.hypot(2.0, 2.0))
    assert LineString(path).intersection(Polygon([[3, 3], [7, 3], [7, 7], [3, 7]]).buffer(
        -1e-6)).length == 0.0
    assert router.path(np.array([1.0, 1.0]), np.array([9.0, 1.0])).tolist() == [[1, 1], [9, 1]]
    path[:] = 0.0  # the caller's copy: the remembered path is not changed
    again = router.path(np.array([1.0, 5.0]), np.array([9.0, 5.0]))
    assert LineString(again).length == pytest.approx(4.0 + 2 * math.hypot(2.0, 2.0))
