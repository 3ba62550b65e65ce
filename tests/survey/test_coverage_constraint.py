"""Issue 16: coverage is a constraint. Every plan the planner returns, at every heading it
tries, sweeps the whole field minus exclusions with F's rectangle; `auto` is the fastest of
those plans.

The sweep is computed here independently of the planner: F is a (swath) x (footprint / 2)
rectangle turned to the lane heading, moved in straight segments between the path's
waypoints, so the ground it sweeps is the union over segments of the convex hull of its two
end rectangles. The planner's stated width tolerance (1 cm, issue 16: a cell up to 1 cm higher
than k swaths still gets k lanes) is granted: F is swept 1 cm wider.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon
from survey_checks import ground_of, unswept_fraction  # the exact sweep check, not the planner's

from gcs_swarm.mission.domain import SurveyTask
from gcs_swarm.survey.planner import (
    candidate_headings_deg,
    plan_survey,
    target_region,
)

GAP_FRACTION = 1e-6  # issue 16 acceptance: covered "to 1e-6 of its area"


def survey(field, footprint_m, overlap=0.0, **kw) -> SurveyTask:
    kw.setdefault("altitude_m", 2.0)
    kw.setdefault("speed_m_s", 1.0)
    return SurveyTask(field_m=np.array(field, float), footprint_width_m=footprint_m,
                      side_overlap=overlap, **kw)


RECT_150_100 = [[0, 0], [150, 0], [150, 100], [0, 100]]


def test_rectangle_150_by_100_auto_has_no_gap_and_the_least_time_of_all_headings() -> None:
    # issue 16: auto picked 82 degrees here with a 7.25 m gap in a corner (98.57 %)
    task = survey(RECT_150_100, 24.0)
    plan = plan_survey(task, 1)
    assert unswept_fraction(plan, task) <= GAP_FRACTION
    times = {}
    for h in range(180):
        fixed = plan_survey(survey(RECT_150_100, 24.0, lane_heading_deg=float(h)), 1)
        assert unswept_fraction(fixed, task) <= GAP_FRACTION, h  # no heading leaves a gap
        times[h] = fixed.duration_s
    assert plan.duration_s <= min(times.values()) + 1e-9
    assert plan.heading_deg == pytest.approx(0.0)  # 7 lanes of 100 m: 770.6 s (90: 788 s)


# --- property test: random fields, holes, acute corners, slanted edges, random swaths ------


@st.composite
def fields(draw: st.DrawFn) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """A field (~20-90 m across) and 0-2 exclusion zones inside it (ENU metres)."""
    kind = draw(st.sampled_from(["convex", "star", "spike"]))
    n = draw(st.integers(3 if kind != "star" else 5, 10))
    jitter = draw(st.lists(st.floats(-0.35, 0.35), min_size=n, max_size=n))
    ang = 2 * np.pi * (np.arange(n) + np.array(jitter)) / n
    if kind == "convex":
        r = np.full(n, draw(st.floats(15.0, 45.0)))
    else:
        r = np.array(draw(st.lists(st.floats(10.0, 45.0), min_size=n, max_size=n)))
    if kind == "spike":  # a long thin spike: corners of a few degrees
        r[0] = draw(st.floats(60.0, 90.0))
    pts = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    field = Polygon(pts).convex_hull if kind == "convex" else Polygon(pts)
    holes = []
    for _ in range(draw(st.integers(0, 2))):
        c = np.array([draw(st.floats(-12.0, 12.0)), draw(st.floats(-12.0, 12.0))])
        size = draw(st.floats(1.0, 6.0))
        rot = draw(st.floats(0.0, np.pi))
        quad = c + size * np.column_stack([np.cos(rot + np.arange(4) * np.pi / 2),
                                           np.sin(rot + np.arange(4) * np.pi / 2)])
        if field.buffer(-1.0).contains(Polygon(quad)):
            holes.append(quad)
    ring = np.asarray(field.exterior.coords)[:-1]
    return ring, tuple(holes)


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(fields(), st.floats(2.0, 20.0), st.integers(1, 3), st.floats(0.0, 0.3),
       st.lists(st.integers(0, 10_000), min_size=2, max_size=2))
def test_every_heading_candidate_sweeps_the_field_minus_exclusions(
        field_holes, footprint_m, n_vehicles, overlap, picks) -> None:
    ring, holes = field_holes
    base = survey(ring, footprint_m, overlap, exclusions_m=holes)
    if ground_of(base).area < 1.0:
        return
    candidates = candidate_headings_deg(target_region(base))
    for pick in picks:
        heading = candidates[pick % len(candidates)]
        task = survey(ring, footprint_m, overlap, exclusions_m=holes, lane_heading_deg=heading)
        plan = plan_survey(task, n_vehicles)
        assert plan.gap_free, (heading, plan.uncovered_m2)
        assert unswept_fraction(plan, task) <= GAP_FRACTION, heading
