"""Issue 16: keep-outs cost what they must. An obstacle whose top is at least the stated
clearance (3 m) below the flight altitude is flown over (no lane, no metre added); a small
keep-out inside the field costs a detour on the lanes that cross it, not a split of the field
into cells; F(t)'s centre never enters a keep-out, and the field is still swept whole."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from gcs_swarm.mission.domain import Obstacle, SurveyTask
from gcs_swarm.survey.keep_outs import OVERFLY_CLEARANCE_M
from gcs_swarm.survey.planner import plan_survey

# issue 16's case: a 0.59 ha field flown at 12 m, 2 lanes / 210 m without obstacles
FIELD = np.array([[0, 0], [110, 0], [110, 54], [0, 54]], float)
TREE_AT = np.array([[55.0, 27.0]])


def task(*obstacles: Obstacle, **kw) -> SurveyTask:
    kw.setdefault("lane_heading_deg", 90.0)  # lanes along the 110 m side
    return SurveyTask(field_m=FIELD, altitude_m=12.0, footprint_width_m=27.0,
                      side_overlap=0.0, speed_m_s=3.0, obstacles=obstacles, **kw)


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
    assert plan.gap_free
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
