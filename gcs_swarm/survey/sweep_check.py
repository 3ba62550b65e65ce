"""Coverage as a constraint: the ground F(t) sweeps along a path, exactly, and lanes for what
it misses.

F is a ``width_m`` x ``depth_m`` rectangle (across x along the lanes of a heading) moved in
straight segments between waypoints, so the ground it sweeps is the union of the convex
hulls of its two end rectangles per segment (shapely, exact up to float round-off). A plan
is gap-free when the target minus that union has an area of at most GAP_FRACTION of the
target's. The check sweeps F ``WIDTH_TOL_M`` wider than planned: the lane count accepts cells
up to that much higher than k swaths (`cells.lane_count`), so strips may be that much (1 cm)
wider than F, far below what a vehicle's positioning resolves.

`patch_lanes` lays a short extra lane over each piece of a gap (a corner the lanes could not
reach without crossing a keep-out): F's centre on a line through the piece's band, inside the
ground the centre may use, spanning the piece along-track.

Positions are mission-frame ENU metres; headings compass degrees (see `cells.TrackFrame`).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Point, box
from shapely.geometry.base import BaseGeometry

from gcs_swarm.survey.cells import WIDTH_TOL_M, TrackFrame, polygons_of

FloatArray = NDArray[np.float64]

#: a plan is gap-free when at most this fraction of its target is left unswept
GAP_FRACTION = 1e-6
_CANDIDATE_YS = 9  # patch lanes: lines tried across a band before giving up on it


def _corners(centres_m: FloatArray, frame: TrackFrame, width_m: float,
             depth_m: float) -> FloatArray:
    """(k, 4, 2) corners of F centred at each of ``centres_m`` (k, 2), ENU metres."""
    u, v = frame.along * depth_m / 2.0, frame.across * width_m / 2.0
    offsets = np.array([-u - v, -u + v, u + v, u - v])
    return np.asarray(centres_m[:, None, :] + offsets[None, :, :])


def swept_ground(path_m: FloatArray, frame: TrackFrame, width_m: float,
                 depth_m: float) -> BaseGeometry:
    """Ground (ENU, shapely) swept by F as its centre runs along ``path_m`` (k, 2)."""
    pts = np.asarray(path_m, dtype=float)[:, :2].reshape(-1, 2)
    if len(pts) == 0:
        return shapely.Polygon()
    rects = _corners(pts, frame, width_m, depth_m)
    if len(pts) == 1:
        return shapely.Polygon(rects[0])
    hulls = shapely.convex_hull(shapely.multipoints(
        np.concatenate([rects[:-1], rects[1:]], axis=1)))
    return shapely.union_all(hulls)


def uncovered(target: BaseGeometry, path_m: FloatArray, frame: TrackFrame, width_m: float,
              depth_m: float) -> BaseGeometry:
    """The part of ``target`` F misses along ``path_m``, F taken WIDTH_TOL_M wider (ENU)."""
    if target.is_empty:
        return shapely.Polygon()
    return target.difference(swept_ground(path_m, frame, width_m + WIDTH_TOL_M, depth_m))


def lanes_uncovered(target: BaseGeometry, lanes: list[FloatArray], frame: TrackFrame,
                    width_m: float, depth_m: float) -> BaseGeometry:
    """What F misses of ``target`` on the lanes (ENU (2, 2) each) alone, F WIDTH_TOL_M wider:
    what lanes must cover whatever the turns and transits between them sweep."""
    if target.is_empty or not lanes:
        return target
    ends = np.asarray(lanes, dtype=float).reshape(-1, 2, 2)
    rects = _corners(ends.reshape(-1, 2), frame, width_m + WIDTH_TOL_M, depth_m).reshape(
        -1, 8, 2)
    return target.difference(shapely.union_all(shapely.convex_hull(shapely.multipoints(rects))))


def gap_free(gap: BaseGeometry, target: BaseGeometry) -> bool:
    """Whether the unswept ``gap`` is at most GAP_FRACTION of ``target``'s area."""
    return bool(gap.area <= GAP_FRACTION * target.area)


def _lane_at(x0: float, x1: float, y_m: float, depth_m: float) -> FloatArray:
    """(2, 2) track-frame lane whose F spans [x0, x1] along-track (a point if shorter)."""
    if x1 - x0 > depth_m:
        return np.array([[x0 + depth_m / 2.0, y_m], [x1 - depth_m / 2.0, y_m]])
    mid = 0.5 * (x0 + x1)
    return np.array([[mid, y_m], [mid, y_m]])


def _band_lane(piece: BaseGeometry, frame: TrackFrame, width_m: float, depth_m: float,
               centre_area: BaseGeometry) -> FloatArray | None:
    """An ENU lane whose F covers ``piece`` (track frame, at most ``width_m`` high), with F's
    centre inside ``centre_area`` all along, or None when no line tried allows it."""
    x0, y0, x1, y1 = piece.bounds
    lo, hi = y1 - width_m / 2.0, y0 + width_m / 2.0  # F's centre line may be anywhere here
    ys = [0.5 * (y0 + y1)]
    ys += sorted({float(np.clip(y, lo, hi)) for y in shapely.get_coordinates(piece)[:, 1]})
    ys += np.linspace(lo, hi, _CANDIDATE_YS).tolist()
    for y in ys:
        lane = frame.to_enu_pts(_lane_at(x0, x1, y, depth_m))
        seg = Point(lane[0]) if np.allclose(lane[0], lane[1]) else LineString(lane)
        if centre_area.covers(seg):
            return lane
    return None


def patch_lanes(gap: BaseGeometry, frame: TrackFrame, width_m: float, depth_m: float,
                centre_area: BaseGeometry) -> list[FloatArray]:
    """ENU lanes (2, 2) whose F covers the pieces of ``gap`` (ENU), F's centre kept inside
    ``centre_area``; a piece higher than F is cut into bands, and a band no line can cover
    from inside ``centre_area`` into halves (twice at most), then left as it is."""
    out: list[FloatArray] = []
    for piece in polygons_of(frame.to_track(gap)):
        x0, y0, x1, y1 = piece.bounds
        bands = max(1, math.ceil((y1 - y0) / width_m))
        todo = [(y0 + k * (y1 - y0) / bands, y0 + (k + 1) * (y1 - y0) / bands, 0)
                for k in range(bands)]
        while todo:
            lo, hi, depth = todo.pop()
            for part in polygons_of(piece.intersection(box(x0 - 1.0, lo, x1 + 1.0, hi))):
                lane = _band_lane(part, frame, width_m, depth_m, centre_area)
                if lane is not None:
                    out.append(lane)
                elif depth < 2:
                    _, p0, _, p1 = part.bounds
                    mid = 0.5 * (p0 + p1)
                    todo += [(p0, mid, depth + 1), (mid, p1, depth + 1)]
    return out


__all__ = ["GAP_FRACTION", "gap_free", "lanes_uncovered", "patch_lanes", "swept_ground",
           "uncovered"]
