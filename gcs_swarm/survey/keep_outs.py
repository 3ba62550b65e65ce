"""The ground a survey keeps out of, and what each keep-out costs the plan (issue 16).

- Exclusion zones are always kept out of.
- An obstacle whose top is at least OVERFLY_CLEARANCE_M below the survey altitude (both above
  the mission origin's ground) is flown over: it is not a keep-out at all and costs nothing.
  Taller obstacles are kept out of by their ``inflate`` distance.
- A keep-out inside the field (not on its edge) costs a local detour or a split of the field
  into cells round it, whichever plan is faster (`HoleRule`): with a detour, lanes are laid
  as if it were not there, and a lane that crosses it leaves the lane, passes it at the
  grown distance (the shortest way round inside the field) and rejoins (`planner`); ground
  beside it that the detour does not sweep gets a patch lane from the coverage check. The
  planner builds the plan that detours round the small keep-outs (grown by the planner's
  margins, bounding box diagonal at most one team swath) and splits round the larger ones,
  the plan that detours round all and the one that splits round all, and keeps the fastest
  gap-free one (the criterion of the auto heading). Keep-outs on the field's edge always
  split the field.

ENU metres, shapely geometries.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from shapely.affinity import rotate
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from gcs_swarm.mission.domain import Obstacle, SurveyTask
from gcs_swarm.survey.cells import polygons_of, region_of

#: an obstacle whose top is this far (m) or more below the survey altitude is flown over
OVERFLY_CLEARANCE_M = 3.0


def flown_over(obstacle: Obstacle, altitude_m: float) -> bool:
    """Whether the survey flies over ``obstacle`` (its top OVERFLY_CLEARANCE_M or more below
    ``altitude_m``, both m above the origin's ground) instead of around it."""
    return obstacle.height_m + OVERFLY_CLEARANCE_M <= altitude_m


def keep_out(task: SurveyTask) -> BaseGeometry:
    """The exclusion zones and the inflated outlines of the obstacles not flown over (ENU).

    Inflated outlines are coarse polygons that contain the round ones: a point obstacle's is
    the octagon round its circle, a polygon's is grown with mitred corners. A detour round
    them then bends at a handful of corners (F stops at each), not at a circle's dozens.
    """
    zones: list[BaseGeometry] = [Polygon(z) for z in task.exclusions_m]
    for obs in task.obstacles:
        if flown_over(obs, task.altitude_m):
            continue
        outline = np.asarray(obs.outline_m, dtype=float)
        if len(outline) < 3:
            # the circumscribed octagon, turned 11.25 deg so that no two of its vertices
            # pair up across lanes of the usual headings (0, 45, 90, 135), where the lane
            # tally would fall back to the slower decomposition
            radius_m = obs.inflate_m / math.cos(math.pi / 8.0)
            octagon = Point(outline[0]).buffer(radius_m, quad_segs=2)
            zones.append(rotate(octagon, 11.25, origin=Point(outline[0])))
        else:
            zones.append(Polygon(outline).buffer(obs.inflate_m, join_style="mitre"))
    return unary_union(zones)


def grown_keep_out(task: SurveyTask, margin_m: float) -> BaseGeometry:
    """`keep_out` grown by ``margin_m`` with mitred corners, bevelled at 1.5 x ``margin_m``
    (it holds the round growth, with a few corners instead of arcs)."""
    return keep_out(task).buffer(margin_m, join_style="mitre", mitre_limit=1.5)


#: How a plan treats the keep-outs inside the field (holes of the ground its lanes cover):
#: "size" detours round the small ones (bounding box diagonal at most one swath) and splits
#: the field round the others; "detour" detours round every one; "split" splits round every
#: one. The planner builds each distinct choice and keeps the fastest (`planner`).
HoleRule = Literal["size", "detour", "split"]
HOLE_RULES: tuple[HoleRule, ...] = ("size", "detour", "split")


def fill_holes(region: BaseGeometry, width_m: float,
               rule: HoleRule = "size") -> tuple[BaseGeometry, BaseGeometry]:
    """(region with the holes ``rule`` detours round filled, those holes): lanes then cross
    a filled hole (a keep-out inside the field, grown by the planner's margins) with a detour
    instead of the field being split round it. ``width_m``: the team's swath, what "small"
    means for the "size" rule. Holes on the field's edge are notches, not holes: they always
    split."""
    filled: list[Polygon] = []
    holes: list[Polygon] = []
    for poly in polygons_of(region):
        keep = []
        for ring in poly.interiors:
            x0, y0, x1, y1 = ring.bounds
            small = float(np.hypot(x1 - x0, y1 - y0)) <= width_m
            if rule == "detour" or (rule == "size" and small):
                holes.append(Polygon(ring))
            else:
                keep.append(ring)
        filled.append(Polygon(poly.exterior, keep))
    if not holes:
        return region, Polygon()
    return region_of(unary_union(filled)), unary_union(holes)


def fill_small_holes(region: BaseGeometry, width_m: float) -> tuple[BaseGeometry, BaseGeometry]:
    """`fill_holes` by the "size" rule: the holes whose bounding box's diagonal is at most
    ``width_m`` (the team's swath) filled."""
    return fill_holes(region, width_m, "size")


__all__ = ["HOLE_RULES", "OVERFLY_CLEARANCE_M", "HoleRule", "fill_holes", "fill_small_holes",
           "flown_over", "grown_keep_out", "keep_out"]
