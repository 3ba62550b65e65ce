"""Issue 16: keep-outs cost what they must. An obstacle whose top is at least the stated
clearance (3 m) below the flight altitude is flown over (no lane, no metre added); a keep-out
inside the field costs a detour on the lanes that cross it or a split of the field into
cells, whichever plan is faster (the field is split only where that shortens the plan);
F(t)'s centre never enters a keep-out, and the field is still swept whole (checked here
independently of the planner: `survey_checks.swept`)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon
from survey_checks import swept

from gcs_swarm.mission.domain import Obstacle, SurveyTask
from gcs_swarm.survey.keep_outs import OVERFLY_CLEARANCE_M, grown_keep_out
from gcs_swarm.survey.planner import (
    CENTRE_CLEARANCE_M,
    KEEP_OUT_MARGIN_M,
    SurveyPlan,
    plan_survey,
)

GAP_FRACTION = 1e-6  # issue 16 acceptance: covered "to 1e-6 of its area"

# issue 16's case: a 0.59 ha field flown at 12 m, 2 lanes / 210 m without obstacles
FIELD = np.array([[0, 0], [110, 0], [110, 54], [0, 54]], float)
TREE_AT = np.array([[55.0, 27.0]])


def task(*obstacles: Obstacle, **kw) -> SurveyTask:
    kw.setdefault("lane_heading_deg", 90.0)  # lanes along the 110 m side
    kw.setdefault("footprint_width_m", 27.0)
    kw.setdefault("field_m", FIELD)
    return SurveyTask(altitude_m=12.0, side_overlap=0.0, speed_m_s=3.0, obstacles=obstacles,
                      **kw)


def unswept_fraction(plan: SurveyPlan, survey: SurveyTask) -> float:
    """What F's rectangle misses along the plan's path of the field minus the keep-outs (as
    the planner states it keeps clear of them: its margins round the inflated outlines)."""
    ground = Polygon(survey.field_m).difference(
        grown_keep_out(survey, KEEP_OUT_MARGIN_M + CENTRE_CLEARANCE_M))
    return float(ground.difference(swept(plan)).area / ground.area)


@pytest.mark.parametrize("heading", [90.0, None])
def test_an_obstacle_below_the_clearance_is_flown_over_at_no_cost(heading) -> None:
    bare = plan_survey(task(lane_heading_deg=heading), 1)
    tree = Obstacle(TREE_AT, height_m=8.0, inflate_m=2.0)  # 8 m top, 12 m flight: 4 m below
    assert tree.height_m + OVERFLY_CLEARANCE_M <= 12.0
    over = plan_survey(task(tree, lane_heading_deg=heading), 1)
    assert over.lane_count == bare.lane_count == 2
    assert over.path_length_m == pytest.approx(bare.path_length_m)
    assert over.gap_free and over.detour_count == 0


def test_a_keep_out_reaching_the_flight_altitude_costs_one_detour_per_lane_it_crosses() -> None:
    bare = plan_survey(task(), 1)
    # a 10 m keep-out (5 m round the trunk) on the line of the upper lane, 11 m tall
    post = Obstacle(np.array([[55.0, 40.5]]), height_m=11.0, inflate_m=5.0)
    plan = plan_survey(task(post), 1)
    assert plan.lane_count == bare.lane_count  # no split of the field: still 2 lanes
    crossed = sum(LineString(lane).distance(Point(55.0, 40.5)) < 5.5 for lane in bare.lanes)
    assert crossed == 1
    assert plan.detour_count <= crossed
    assert plan.gap_free and unswept_fraction(plan, task(post)) <= GAP_FRACTION
    keep_out = Point(55.0, 40.5).buffer(5.0)
    assert LineString(plan.path_m[:, :2]).intersection(keep_out).length == 0.0
    # the detour costs metres, far fewer than a split (issue 16: 2 -> 5 lanes, 210 -> 296 m)
    assert plan.path_length_m < bare.path_length_m + 2 * np.pi * 5.5


def test_an_obstacle_within_the_clearance_is_kept_out_of() -> None:
    # on the lower lane's line, 2 m below the flight: too close to fly over
    tall = Obstacle(np.array([[55.0, 13.5]]), height_m=10.0, inflate_m=2.0)
    plan = plan_survey(task(tall), 1)
    assert plan.detour_count == 1 and plan.gap_free
    # F's centre keeps the inflate distance plus the planner's 0.5 m margins
    assert LineString(plan.path_m[:, :2]).distance(Point(55.0, 13.5)) >= 2.5 - 1e-6


@pytest.mark.parametrize(("footprint_m", "post_y_m"), [(9.0, 27.0), (6.0, 22.0)])
def test_a_10_m_keep_out_across_two_lanes_adds_at_most_one_detour_on_each(
        footprint_m, post_y_m) -> None:
    """Lanes 9 m and 6 m apart: the 10 m keep-out (11 m with the margins, wider than a swath)
    crosses two lane lines; the detour beats splitting the field round it (12 and 16
    lanes), so each crossed lane gets one detour and no lane is added by a split."""
    bare = plan_survey(task(footprint_width_m=footprint_m), 1)
    post = Obstacle(np.array([[55.0, post_y_m]]), height_m=11.0, inflate_m=5.0)
    survey = task(post, footprint_width_m=footprint_m)
    plan = plan_survey(survey, 1)
    crossed = sum(LineString(lane).distance(Point(55.0, post_y_m)) < 5.5
                  for lane in bare.lanes)
    assert crossed == 2
    assert plan.holes_split == 0 and 1 <= plan.detour_count <= crossed
    assert plan.lane_count == bare.lane_count
    assert plan.gap_free and unswept_fraction(plan, survey) <= GAP_FRACTION
    keep_out = Point(55.0, post_y_m).buffer(5.0)
    assert LineString(plan.path_m[:, :2]).intersection(keep_out).length == 0.0


# a 200 x 100 m field flown with a 20 m swath, lanes east-west (5 lanes without keep-outs)
WIDE = np.array([[0, 0], [200, 0], [200, 100], [0, 100]], float)
SQUARE = np.array([[0, 0], [100, 0], [100, 100], [0, 100]], float)


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


@pytest.mark.parametrize(("field", "zone", "split"), [
    # a 10 m ring of ground round an 80 x 80 m exclusion: detouring round the middle on every
    # lane flies it twice over (374 s); split into its four sides, 194 s
    (SQUARE, _box(10, 10, 90, 90), True),
    # a 40 x 30 m exclusion (wider than a swath): one detour on the lane through it (432 s)
    # beats splitting the field round it into four cells (517 s)
    (WIDE, _box(80, 35, 120, 65), False),
    # an 8 x 8 m exclusion (a shed): a detour (424 s), splitting doubles the lanes (653 s)
    (WIDE, _box(96, 46, 104, 54), False),
])
def test_the_field_is_split_round_a_keep_out_only_where_that_shortens_the_plan(
        field, zone, split) -> None:
    survey = task(field_m=field, footprint_width_m=20.0, exclusions_m=(zone,))
    plan = plan_survey(survey, 1)
    detoured = plan_survey(survey, 1, holes="detour")
    splits = plan_survey(survey, 1, holes="split")
    assert detoured.holes_split == 0 and detoured.detour_count >= 1
    assert splits.holes_split == 1 and splits.detour_count == 0
    assert (plan.holes_split == 1) is split
    assert plan.detour_count == (0 if split else detoured.detour_count)
    # the criterion of the auto heading: the least flight time (both are gap-free)
    assert plan.duration_s == pytest.approx(min(detoured.duration_s, splits.duration_s))
    assert (splits.duration_s < detoured.duration_s) is split
    assert plan.gap_free and unswept_fraction(plan, survey) <= GAP_FRACTION
