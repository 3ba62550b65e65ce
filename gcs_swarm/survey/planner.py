"""Survey planner (issue 5): a SurveyTask and a team size -> F(t) over a boustrophedon.

F(t) is a horizontal rectangle at the survey altitude, ``swath_width_m`` = n x footprint x
(1 - side_overlap) across the lanes (the n Voronoi cells across it are then one overlapped
footprint apart) and ``depth_m`` = footprint / 2 along them, translated by a `WaypointPath`
along the lanes at g0 with bounded acceleration, stopping at every corner.

Why depth = footprint / 2: lanes end half a depth (footprint / 4) inside the field, so
every camera (reaching footprint / 2 ahead of its vehicle) still overlaps the field's edge
by footprint / 4, a margin for tracking lag. Where the edge is slanted to the lanes or the
corner is acute, a lane runs on until F has swept its whole strip (F's centre then up to
half F's diagonal past the edge), and the F(t) flown (`SurveyPlan.motion`, a `ClippedPath`)
is clipped to the field minus the keep-outs, so no vehicle leaves the allowed ground.

Coverage is a constraint (issue 16): every plan is checked exactly (`sweep_check`: the
target minus the ground F sweeps along the whole path, shapely); what a keep-out hides from
a lane gets a patch lane, and `auto` picks the fastest gap-free plan over its candidate
headings. `SurveyPlan.uncovered_m2` says what is still missed. Keep-outs inside the field
are detoured round or split round, whichever plan is faster by the same criterion
(`keep_outs.HoleRule`): the field is split only where that shortens the plan.

The ground swept by F(t) is inside what the cameras see (cells are w/n x depth, the
footprint is at least that), so the planner's coverage arguments are made with F(t) alone.

All positions are mission-frame ENU metres; headings are compass degrees (0 = lanes running
north, 90 = east), taken modulo 180.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import LineString, MultiPoint, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from gcs_swarm.coverage.motion import TrapezoidProfile, WaypointPath
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.domain import SurveyTask
from gcs_swarm.survey.cells import (
    Cell,
    TrackFrame,
    cell_lanes,
    decompose,
    lane_count,
    polygons_of,
    region_of,
    tally_lanes,
)
from gcs_swarm.survey.clipped import ClippedPath
from gcs_swarm.survey.detail import SIMPLIFY_TOL_M, covering, inside, vertex_count
from gcs_swarm.survey.keep_outs import HOLE_RULES, HoleRule, fill_holes, grown_keep_out
from gcs_swarm.survey.routing import Router
from gcs_swarm.survey.sweep_check import (
    GAP_FRACTION,
    gap_free,
    lanes_uncovered,
    patch_lanes,
    uncovered,
)

FloatArray = NDArray[np.float64]

HEADING_STEP_DEG = 1.0  # brute-force resolution of `auto` (plus hull and long edges)
_LONG_EDGES = 16  # auto also tries the directions of the field's this many longest edges
_MAX_BUILDS = 16  # auto: plans built at most (in the order of their time bounds)
_SLIVER_M = 1e-4  # replan: uncovered strips thinner than this are float noise
KEEP_OUT_MARGIN_M = 0.3  # F(t) keeps this far from keep-outs: vehicles lag their centroids
CENTRE_CLEARANCE_M = 0.2  # ... and F's centre this much farther (the clip stays a straight cut)


@dataclass(frozen=True)
class SurveyPlan:
    """A planned survey: lanes, the path of F(t)'s centre, and F(t) itself.

    ``lanes`` are (2, 2) ENU segments in flight order and direction; ``path_m`` (k, 3) the
    waypoints of F's centre (lanes joined by turns and transits) at the survey altitude;
    ``path_motion`` moves ``region0`` (F(0)'s rectangle, centred on ``path_m[0]``) along it
    from ``start_s``; ``motion`` is that rectangle clipped at every instant to the allowed
    ground (`allowed_region`): the F(t) the team flies (`motion_for` returns it).
    ``target`` is the ground region (shapely, ENU) the plan covers.
    """

    lanes: tuple[FloatArray, ...]
    path_m: FloatArray
    region0: PlanarRegion
    motion: ClippedPath
    path_motion: WaypointPath
    lane_count: int
    turn_count: int
    swath_length_m: float  # sum of lane lengths
    path_length_m: float  # lanes + turns + transits
    duration_s: float
    swath_width_m: float
    heading_deg: float
    depth_m: float
    n_vehicles: int
    start_s: float
    task: SurveyTask
    target: BaseGeometry
    uncovered_m2: float = 0.0  # target area F misses along the path (`sweep_check`), m^2
    #: the target's vertices, and those of the outline the lanes were laid over (fewer when
    #: a detailed boundary was simplified, `detail`)
    boundary_vertices: tuple[int, int] = (0, 0)
    #: detours round keep-outs inside the field (a lane in k + 1 pieces has k); ``lanes``
    #: lists pieces
    detour_count: int = 0
    #: how the keep-outs inside the field were treated (`keep_outs.HoleRule`: the fastest of
    #: detouring round the small ones and splitting round the others, round all, or none)
    hole_rule: HoleRule = "size"
    #: keep-outs inside the field the field was split round (the others are detoured round)
    holes_split: int = 0

    @property
    def gap_free(self) -> bool:
        """F sweeps the whole target (up to GAP_FRACTION of its area)."""
        return self.uncovered_m2 <= GAP_FRACTION * self.target.area


def swath_width_m(task: SurveyTask, n_vehicles: int) -> float:
    """The team's across-track width w = n x footprint x (1 - side_overlap), m."""
    return n_vehicles * task.footprint_width_m * (1.0 - task.side_overlap)


def transit_region(task: SurveyTask) -> BaseGeometry:
    """Where F's centre may travel between lanes and round a small keep-out: the field minus
    keep-out zones grown by the margins (ENU)."""
    # F's centre keeps clear of the ground F is clipped off (allowed_region), so the clip
    # is a straight cut that leaves F convex (see ClippedPath)
    grown = grown_keep_out(task, KEEP_OUT_MARGIN_M + CENTRE_CLEARANCE_M)
    return Polygon(task.field_m).difference(grown)


def allowed_region(task: SurveyTask) -> BaseGeometry:
    """Where vehicles may fly during the survey: the field minus keep-outs grown by
    KEEP_OUT_MARGIN_M (tracking lag), ENU. F(t) is clipped to it (`ClippedPath`)."""
    grown = grown_keep_out(task, KEEP_OUT_MARGIN_M)
    return region_of(Polygon(task.field_m).difference(grown))


def target_region(task: SurveyTask) -> BaseGeometry:
    """The ground to cover: field minus headland, exclusions and inflated obstacles (ENU);
    keep-outs grown by the margins as F's centre keeps out of them (mitred, bevelled at
    1.5 x: at most 0.25 m more than a round growth at a corner)."""
    inner = Polygon(task.field_m).buffer(-task.headland_m, join_style="mitre")
    grown = grown_keep_out(task, KEEP_OUT_MARGIN_M + CENTRE_CLEARANCE_M)
    return region_of(inner.difference(grown))


def _rectangle(centre_m: FloatArray, frame: TrackFrame, width_m: float, depth_m: float,
               altitude_m: float) -> FloatArray:
    """(4, 3) counter-clockwise corners of F: depth along ``frame.along``, width across."""
    u, v = frame.along * depth_m / 2.0, frame.across * width_m / 2.0
    c = np.asarray(centre_m, dtype=float)[:2]
    corners = np.array([c - u - v, c - u + v, c + u + v, c + u - v])
    return np.column_stack([corners, np.full(4, altitude_m)])


def _track_lanes(target: BaseGeometry, frame: TrackFrame, width_m: float,
                 depth_m: float, reach_m: float = 0.0,
                 cells: list[Cell] | None = None) -> list[list[FloatArray]]:
    """Per boustrophedon cell, its lanes in the track frame (sorted across-track).

    Lanes may run past a slanted edge by up to ``reach_m`` (see `cell_lanes`). ``cells``:
    ``decompose(frame.to_track(target))`` when the caller has it already.
    """
    if cells is None:
        cells = decompose(frame.to_track(target))
    return [cell_lanes(c, width_m, depth_m, reach_m=reach_m) for c in cells]


def _pull_inside(lane: FloatArray, region: BaseGeometry) -> FloatArray:
    """The lane (2, 2) shortened to its longest piece inside ``region``, same direction."""
    cut = LineString(lane).intersection(region)
    pieces = [g for g in getattr(cut, "geoms", [cut]) if isinstance(g, LineString)
              and not g.is_empty]
    if not pieces:
        return lane
    piece = np.asarray(max(pieces, key=lambda g: g.length).coords)[[0, -1]]
    if np.dot(piece[1] - piece[0], lane[1] - lane[0]) < 0:
        piece = piece[::-1]
    return np.asarray(piece, dtype=float)


def _pieces_inside(lane: FloatArray, region: BaseGeometry) -> FloatArray:
    """The lane (2, 2) cut to its pieces inside ``region``, in order along it, as one
    (2k, 2) array (piece i is rows 2i, 2i + 1): a lane across a small keep-out comes out in
    two pieces, joined in flight by a detour; the lane itself if nothing is inside."""
    cut = LineString(lane).intersection(region)
    pieces = [np.asarray(g.coords)[[0, -1]] for g in getattr(cut, "geoms", [cut])
              if isinstance(g, LineString) and not g.is_empty and g.length > 1e-6]
    if not pieces:
        return lane
    d = lane[1] - lane[0]
    pieces = [p if np.dot(p[1] - p[0], d) >= 0 else p[::-1] for p in pieces]
    pieces.sort(key=lambda p: float(np.dot(p[0] - lane[0], d)))
    return np.vstack(pieces)


_Entry = tuple[int, bool, bool]  # (cell index, lanes reversed, first lane flipped)


def _order(cells: list[list[FloatArray]], first: _Entry) -> list[FloatArray]:
    """Lanes (ENU, directed) in flight order: boustrophedon inside a cell, nearest cell next.

    The first cell and its entry are given; every later cell is entered at its first or
    last lane, either way along it, whichever entry is nearest the current position.
    """
    todo = [list(lanes) for lanes in cells]
    ordered: list[FloatArray] = []
    here: FloatArray | None = None
    while todo:
        best: tuple[float, int, bool, bool] | None = None
        if here is None:
            best = (0.0, *first)
        for i, lanes in enumerate(todo if here is not None else []):
            for rev in (False, True):
                for flip in (False, True):
                    seq = lanes[::-1] if rev else lanes
                    entry = seq[0][-1] if flip else seq[0][0]
                    d = float(np.linalg.norm(entry - here))
                    if best is None or d < best[0] - 1e-9:
                        best = (d, i, rev, flip)
        assert best is not None
        _, i, rev, flip = best
        seq = todo.pop(i)
        seq = seq[::-1] if rev else seq
        for k, lane in enumerate(seq):
            forward = (k % 2 == 0) != flip
            ordered.append(lane if forward else lane[::-1])
        here = ordered[-1][-1]
    return ordered


def _first_cells(cells: list[list[FloatArray]], lead_m: FloatArray | None) -> list[int]:
    """Cells worth trying first: the outermost two across-track, or the three nearest lead."""
    if lead_m is None or len(cells) <= 3:
        return sorted({0, len(cells) - 1}) if lead_m is None and cells else list(range(len(cells)))
    here = np.asarray(lead_m, dtype=float)[:2]
    gaps = [min(float(np.linalg.norm(p - here)) for lane in (c[0], c[-1]) for p in lane[[0, -1]])
            for c in cells]
    return [int(i) for i in np.argsort(gaps)[:3]]


def _join(lanes: list[FloatArray], router: Router, prefix_m: FloatArray | None) -> FloatArray:
    """(k, 2) waypoints: the lanes joined by shortest transits inside the router's region."""
    pts: list[FloatArray] = []
    here = None if prefix_m is None else np.asarray(prefix_m, dtype=float)[:2]
    if here is not None:
        pts.append(here)
    for piece in (p for lane in lanes for p in lane.reshape(-1, 2, 2)):
        if here is not None:  # between pieces of a lane: the detour round a small keep-out
            pts.extend(router.path(here, piece[0])[1:-1])
        pts.extend([piece[0], piece[1]])
        here = piece[1]
    out = [pts[0]] if pts else []
    for p in pts[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-9:
            out.append(p)
    return np.array(out).reshape(-1, 2)


def _polyline_length(pts: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


def _lane_area(task: SurveyTask, width_m: float, depth_m: float) -> BaseGeometry:
    """Where F's centre may be on a lane (ENU): the field grown by half F's diagonal (a lane
    swept to the end of its strip stays that close to the field, see `cell_lanes`), minus
    keep-outs grown by the margins (mitred). F itself is clipped to the field (`ClippedPath`)."""
    grown = grown_keep_out(task, KEEP_OUT_MARGIN_M + CENTRE_CLEARANCE_M)
    reach_m = math.hypot(width_m / 2.0, depth_m / 2.0) + SIMPLIFY_TOL_M + 1e-3
    return covering(Polygon(task.field_m)).buffer(reach_m, join_style="mitre").difference(grown)


def _route(cells: list[list[FloatArray]], router: Router, lead: FloatArray | None,
           prefix_m: FloatArray | None) -> tuple[list[FloatArray], FloatArray]:
    """Lanes in flight order and the (k, 2) path joining them: of every start (cell, end,
    direction) the shortest whole path; from a given point the transit to the first lane
    counts too. ``prefix_m``: where the path starts (a re-plan), else at the first lane."""
    lanes: list[FloatArray] = []
    best_len = np.inf
    for first in [(i, r, f) for i in _first_cells(cells, lead) for r in (False, True)
                  for f in (False, True)]:
        cand = _order(cells, first)
        length = _polyline_length(_join(cand, router, lead))
        if length < best_len - 1e-6:
            lanes, best_len = cand, length
    return lanes, _join(lanes, router, prefix_m)  # start_near only picks the start


def _lanes_by_cell(target: BaseGeometry, frame: TrackFrame, width: float, depth: float,
                   areas: tuple[BaseGeometry, BaseGeometry],
                   cells_track: list[Cell] | None) -> list[list[FloatArray]]:
    """ENU lanes per cell: each swept to its strip's ends (`cell_lanes`, no reach limit),
    cut to its longest piece clear of the large keep-outs (``areas[0]``), then to its pieces
    clear of the small ones too (``areas[1]``: a detour between them)."""
    clear_of_large, clear = areas
    return [[_pieces_inside(_pull_inside(frame.to_enu_pts(lane), clear_of_large), clear)
             for lane in lanes]
            for lanes in _track_lanes(target, frame, width, depth, reach_m=math.inf,
                                      cells=cells_track)
            if lanes]


def _hole_grounds(target: BaseGeometry, width_m: float) -> dict[HoleRule, BaseGeometry]:
    """Per distinct `HoleRule`: the ground lanes are laid over (`fill_holes`). Rules that
    fill the same holes are one entry (the first in HOLE_RULES); a field without keep-outs
    inside has only "size"."""
    out: dict[HoleRule, BaseGeometry] = {}
    seen: set[int] = set()
    for rule in HOLE_RULES:
        ground, _ = fill_holes(covering(target), width_m, rule)
        left = sum(len(p.interiors) for p in polygons_of(ground))
        if left not in seen:  # the rules' filled sets are nested: the count tells them apart
            seen.add(left)
            out[rule] = ground
    return out


def _build_best(task: SurveyTask, target: BaseGeometry, n_vehicles: int, heading_deg: float,
                start_near_m: FloatArray | None, start_s: float, prefix_m: FloatArray | None,
                router: Router, holes: HoleRule | None = None) -> SurveyPlan:
    """The best plan (`_rank`) along ``heading_deg`` over the distinct `HoleRule` choices
    (only ``holes`` if given): split the field round a keep-out inside it only where that
    beats the detour."""
    best: SurveyPlan | None = None
    rules = [holes] if holes is not None else list(
        _hole_grounds(target, swath_width_m(task, n_vehicles)))
    for rule in rules:
        plan = _build(task, target, n_vehicles, heading_deg, start_near_m, start_s, prefix_m,
                      router, None, rule)
        if best is None or _rank(plan) < _rank(best):
            best = plan
    assert best is not None
    return best


def _build(task: SurveyTask, target: BaseGeometry, n_vehicles: int, heading_deg: float,
           start_near_m: FloatArray | None, start_s: float, prefix_m: FloatArray | None,
           router: Router, cells_track: list[Cell] | None = None,
           rule: HoleRule = "size") -> SurveyPlan:
    """The plan along ``heading_deg`` treating keep-outs inside the field by ``rule``;
    ``cells_track``: the lanes' ground's `decompose` along it, when the caller has it.

    Coverage is checked exactly (`sweep_check.uncovered`: the target minus the ground F
    sweeps along the whole path); what the lanes miss (a strip's end a keep-out hides from
    its lane) gets patch lanes, and the check is made again: ``uncovered_m2`` is what is
    still missed (0 up to round-off for a gap-free plan).
    """
    frame = TrackFrame(heading_deg)
    width = swath_width_m(task, n_vehicles)
    depth = task.footprint_width_m / 2.0
    centre_area = _lane_area(task, width, depth).buffer(1e-6)
    shapely.prepare(centre_area)
    # lanes over a detailed outline's simplification (`detail`), the keep-outs the rule
    # detours round filled in: lanes cross them with a detour (`keep_outs`)
    ground, small = fill_holes(covering(target), width, rule)
    # (the centre keeps out of a mitred growth of the same keep-outs: grown alike)
    clear_of_large = centre_area if small.is_empty else centre_area.union(
        small.buffer(KEEP_OUT_MARGIN_M + CENTRE_CLEARANCE_M, join_style="mitre"))
    cells = _lanes_by_cell(ground, frame, width, depth, (clear_of_large, centre_area),
                           cells_track)
    lead = prefix_m if prefix_m is not None else start_near_m
    lanes, path2 = _route(cells, router, lead, prefix_m)
    gap = uncovered(target, path2, frame, width, depth)
    for attempt in range(3):
        if gap_free(gap, target):
            break
        # patch what the path misses; a new order's transits may then miss what the old
        # ones swept, so at last patch all the lanes alone miss (the path holds them all)
        basis = gap if attempt < 2 else lanes_uncovered(
            target, [p for lane in lanes for p in lane.reshape(-1, 2, 2)], frame, width, depth)
        patches = patch_lanes(basis, frame, width, depth, centre_area)
        if not patches:
            break
        cells = sorted([*cells, *([p] for p in patches)],
                       key=lambda c: float(c[0][0] @ frame.across))
        lanes, path2 = _route(cells, router, lead, prefix_m)
        gap = uncovered(target, path2, frame, width, depth)
    if len(path2) == 0:  # nothing to cover: F(t) rests where it is (or at the field's centre)
        rest = prefix_m if prefix_m is not None else np.array(target.centroid.coords[0])
        path2 = np.asarray(rest, dtype=float)[:2].reshape(1, 2)
    path_m = np.column_stack([path2, np.full(len(path2), task.altitude_m)])
    region0 = PlanarRegion(_rectangle(path_m[0], frame, width, depth, task.altitude_m))
    motion = WaypointPath(region0, path_m, task.speed_m_s, task.max_accel_m_s2, start_s=start_s)
    pieces = [p for lane in lanes for p in lane.reshape(-1, 2, 2)]
    return SurveyPlan(
        lanes=tuple(pieces),
        path_m=path_m,
        region0=region0,
        motion=ClippedPath(motion, inside(allowed_region(task)), task.altitude_m,
                           keep_out=grown_keep_out(task, KEEP_OUT_MARGIN_M)),
        path_motion=motion,
        lane_count=len(lanes),
        turn_count=max(len(lanes) - 1, 0),
        swath_length_m=float(sum(np.linalg.norm(p[1] - p[0]) for p in pieces)),
        detour_count=len(pieces) - len(lanes),
        path_length_m=_polyline_length(path2),
        duration_s=motion.end_s - start_s,
        swath_width_m=width,
        heading_deg=heading_deg % 180.0,
        depth_m=depth,
        n_vehicles=n_vehicles,
        start_s=start_s,
        task=task,
        target=target,
        uncovered_m2=float(gap.area),
        boundary_vertices=(vertex_count(target), vertex_count(covering(target))),
        hole_rule=rule,
        holes_split=sum(len(p.interiors) for p in polygons_of(ground)),
    )


def candidate_headings_deg(region: BaseGeometry) -> list[float]:
    """Headings `auto` tries: every HEADING_STEP_DEG in [0, 180), and the directions of the
    _LONG_EDGES longest edges of the region's convex hull and of its own rings (a detailed
    boundary has thousands of edges: lanes along its long straight sides and its hull are
    the ones that save turns)."""

    def longest(pts: FloatArray, ring: NDArray[np.intp]) -> FloatArray:
        d = (pts[1:] - pts[:-1])[ring[1:] == ring[:-1]]
        return d[np.argsort(-np.hypot(d[:, 0], d[:, 1]))[:_LONG_EDGES]]

    hull_pts, hull_ring = shapely.get_coordinates(region.convex_hull.boundary,
                                                  return_index=True)
    pts, ring = shapely.get_coordinates(region.boundary, return_index=True)
    dirs = np.vstack([longest(hull_pts, hull_ring), longest(pts, ring)])
    dirs = dirs[np.hypot(dirs[:, 0], dirs[:, 1]) > 1e-9]
    edges = np.degrees(np.arctan2(dirs[:, 0], dirs[:, 1])) % 180.0
    grid = np.arange(0.0, 180.0, HEADING_STEP_DEG)
    return sorted({round(float(h), 9) % 180.0 for h in np.concatenate([grid, edges])})


def _profile_s(length_m: float, task: SurveyTask) -> float:
    """Time (s) F takes over one straight segment from rest to rest (`WaypointPath`)."""
    if length_m <= 0.0:
        return 0.0
    return TrapezoidProfile(length_m, task.speed_m_s, task.max_accel_m_s2).duration_s


def _least_time_s(lengths_m: Iterable[float], spacings_m: Iterable[float],
                  task: SurveyTask) -> float:
    """A lower bound (s) of a plan's flight time: its lanes (each at least as long as the
    centre-line lane of `tally_lanes`, each a segment of its own) and the turns between
    neighbouring lanes of a cell (each at least their spacing long); transits and patch
    lanes only add to it (a path of several segments takes longer than their sum straight)."""
    return (sum(_profile_s(x, task) for x in lengths_m)
            + sum(_profile_s(x, task) for x in spacings_m))


def _exact_bound(cells: list[Cell], width_m: float, depth_m: float,
                 task: SurveyTask) -> float:
    """`_least_time_s` from `decompose`'s cells (where the tally is not sure)."""
    lengths: list[float] = []
    spacings: list[float] = []
    for cell in cells:
        lanes = cell_lanes(cell, width_m, depth_m)
        lengths += [float(np.linalg.norm(lane[1] - lane[0])) for lane in lanes]
        k = lane_count(cell.y_max_m - cell.y_min_m, width_m)
        spacings += [(cell.y_max_m - cell.y_min_m) / max(k, 1)] * max(len(lanes) - 1, 0)
    return _least_time_s(lengths, spacings, task)


def best_heading_deg(task: SurveyTask, n_vehicles: int, target: BaseGeometry,
                     router: Router, start_near_m: FloatArray | None = None) -> float:
    """The heading `auto` picks: the fastest gap-free plan (`_auto_plan`)."""
    return _auto_plan(task, n_vehicles, target, router, start_near_m, 0.0).heading_deg


def _rank(plan: SurveyPlan) -> tuple[bool, float, int, float]:
    """Gap-free first, then the least flight time, the fewest turns, the shortest path (the
    auto heading's criterion, and the detour-or-split choice's)."""
    return (not plan.gap_free, round(plan.duration_s, 6), plan.turn_count,
            round(plan.path_length_m, 6))


def _auto_plan(task: SurveyTask, n_vehicles: int, target: BaseGeometry, router: Router,
               start_near_m: FloatArray | None, start_s: float,
               holes: HoleRule | None = None) -> SurveyPlan:
    """The gap-free plan of least flight time over `candidate_headings_deg` and the distinct
    detour-or-split choices (`HoleRule`; ``holes``: that choice only).

    Every candidate (heading, choice) gets a lower bound of its flight time (`_least_time_s`,
    from the sweep `tally_lanes` of the ground that choice lays lanes over, or `decompose`
    where the sweep is not sure); candidates are then built in the order of their bounds
    until the next bound is no better than the best gap-free plan found (then the winner is
    the fastest of all candidates: on plain fields, where the bound is close) or _MAX_BUILDS
    are built (irregular fields, where transits between cells make the bound loose: the
    fastest of the most promising). Should none be gap-free (keep-outs that hide ground from
    every heading), the plan that misses least wins.
    """
    width = swath_width_m(task, n_vehicles)
    depth = task.footprint_width_m / 2.0
    grounds = _hole_grounds(target, width)  # as `_build` lays the lanes, per choice
    if holes is not None:
        grounds = {holes: fill_holes(covering(target), width, holes)[0]}
    cells: dict[tuple[float, HoleRule], list[Cell]] = {}  # decompose, shared with _build
    bounds: dict[tuple[float, HoleRule], float] = {}
    order = {rule: k for k, rule in enumerate(HOLE_RULES)}
    for h in candidate_headings_deg(next(iter(grounds.values()))):
        for rule, ground in grounds.items():
            tally = tally_lanes(TrackFrame(h).to_track(ground), width, depth)
            if tally.sure:
                bounds[h, rule] = _least_time_s(tally.lane_lengths_m, tally.turn_spacings_m,
                                                task)
            else:
                cut = cells[h, rule] = decompose(TrackFrame(h).to_track(ground))
                bounds[h, rule] = _exact_bound(cut, width, depth, task)
    best: SurveyPlan | None = None
    ranked = sorted(bounds, key=lambda k: (bounds[k], k[0], order[k[1]]))
    for built, (h, rule) in enumerate(ranked):
        if built >= _MAX_BUILDS or (best is not None and best.gap_free
                                    and bounds[h, rule] >= best.duration_s - 1e-6):
            break
        plan = _build(task, target, n_vehicles, h, start_near_m, start_s, None, router,
                      cells.get((h, rule)), rule)
        if best is None or _rank(plan) < _rank(best):
            best = plan
    assert best is not None
    return best


def plan_survey(task: SurveyTask, n_vehicles: int, *,
                start_near_m: ArrayLike | None = None, start_s: float = 0.0,
                holes: HoleRule | None = None) -> SurveyPlan:
    """Plan the whole survey for ``n_vehicles``: lanes, F(0) and its motion from ``start_s``.

    ``start_near_m`` (ENU, e.g. the team's take-off centroid) picks the starting lane end;
    without it the survey starts at the first lane's low along-track end. ``holes``: how to
    treat keep-outs inside the field (`keep_outs.HoleRule`); default the fastest plan of
    the distinct choices (the field is split round a keep-out only where that is faster).
    """
    if n_vehicles < 1:
        raise ValueError(f"a survey needs at least one vehicle, got {n_vehicles}")
    target = target_region(task)
    router = Router(inside(transit_region(task)))
    near = None if start_near_m is None else np.asarray(start_near_m, dtype=float)
    if task.lane_heading_deg is None:  # the winner is built already, with these arguments
        return _auto_plan(task, n_vehicles, target, router, near, start_s, holes)
    return _build_best(task, target, n_vehicles, task.lane_heading_deg, near, start_s, None,
                       router, holes=holes)


_Segment = tuple[FloatArray, FloatArray, float, TrapezoidProfile]


def _segment_times(plan: SurveyPlan) -> list[_Segment]:
    """(start, end, start time, profile) of each non-empty path segment (as WaypointPath)."""
    out = []
    t = plan.start_s
    for a, b in zip(plan.path_m[:-1, :2], plan.path_m[1:, :2], strict=True):
        length = float(np.linalg.norm(b - a))
        if length == 0.0:
            continue
        prof = TrapezoidProfile(length, plan.task.speed_m_s, plan.task.max_accel_m_s2)
        out.append((a, b, t, prof))
        t += prof.duration_s
    return out


def covered_by(plan: SurveyPlan, until_s: float) -> BaseGeometry:
    """Ground swept by F(t) from the plan's start until ``until_s`` (ENU, shapely)."""
    frame = TrackFrame(plan.heading_deg)
    pieces: list[BaseGeometry] = []

    def rect(c: FloatArray) -> FloatArray:
        return _rectangle(c, frame, plan.swath_width_m, plan.depth_m, 0.0)[:, :2]

    pieces.append(Polygon(rect(plan.path_m[0, :2])))
    for a, b, t0, prof in _segment_times(plan):
        if until_s <= t0:
            break
        dist, _ = prof.at(until_s - t0)
        end = a + (b - a) * (dist / prof.length_m)
        pieces.append(MultiPoint(np.vstack([rect(a), rect(end)])).convex_hull)
    return unary_union(pieces)


def centre_at(plan: SurveyPlan, t_s: float) -> FloatArray:
    """F(t)'s centre at time t_s, ENU metres (3,)."""
    return np.asarray(plan.path_motion.region_at(t_s).vertices_m.mean(axis=0))


def replan_remaining(plan: SurveyPlan, progress_s: float, n_remaining: int) -> SurveyPlan:
    """Re-plan what is still uncovered at ``progress_s`` for ``n_remaining`` vehicles.

    The new F(t) is narrower (w shrinks with the team, section 6.2), starts where the old
    one is at ``progress_s`` and covers plan.target minus the ground already swept, so the
    union of both plans' swept ground is the whole target. Same lane heading.
    """
    if n_remaining < 1:
        raise ValueError(f"cannot re-plan for {n_remaining} vehicles")
    done = covered_by(plan, progress_s).buffer(1e-6)
    rest = plan.target.difference(done).buffer(-_SLIVER_M, join_style="mitre").buffer(
        _SLIVER_M, join_style="mitre")
    remaining = region_of(rest.intersection(plan.target)) if polygons_of(rest) else rest
    here = centre_at(plan, progress_s)[:2]
    router = Router(inside(transit_region(plan.task)))
    return _build_best(plan.task, remaining, n_remaining, plan.heading_deg, here, progress_s,
                       here, router)


def lane_coverage(plan: SurveyPlan) -> BaseGeometry:
    """Ground swept by F(t) over the whole plan (ENU, shapely)."""
    return covered_by(plan, plan.motion.end_s + 1.0)


__all__ = [
    "KEEP_OUT_MARGIN_M",
    "SurveyPlan",
    "allowed_region",
    "best_heading_deg",
    "candidate_headings_deg",
    "centre_at",
    "covered_by",
    "lane_coverage",
    "plan_survey",
    "replan_remaining",
    "swath_width_m",
    "target_region",
    "transit_region",
]
