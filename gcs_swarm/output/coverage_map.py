"""Ground coverage map of a field after a run: which cells each vehicle's footprint saw.

Pure numpy/scipy/shapely. The map is a grid of square cells (``cell_m`` wide, default 0.25 m,
the same spacing as summary.json's ``coverage_fraction``) over the field's bounding box; a cell
is sampled at its centre. A cell "seen" by a vehicle lies within that vehicle's footprint at
some point of its live track; ``counts`` is the number of *distinct* vehicles that saw a cell
(a vehicle passing twice still counts once). Footprints are north-up squares of the camera's
ground width (Chebyshev distance, as `metrics.survey_coverage_fraction`), or discs of the
sensing range for a path task without a camera. Between two consecutive live samples of a
vehicle the track is densified to half a cell, so the map shows the swept footprint and does
not depend on the logging rate.

Widest gap: gaps are field cells (outside exclusion zones) seen by no vehicle. Their width is
the diameter of the largest disc inscribed in the union of the uncovered cells, from the
Euclidean distance transform on the grid refined x2 (each cell split into 2 x 2 half-cells; d =
distance of a half-cell centre to the nearest covered half-cell centre, in half-cells):
``widest_gap_m = max d x cell_m``. An uncovered strip k cells wide measures exactly k cells,
a single cell one cell; the true (continuous) width of a strip holding k cell centres is within
one cell of that. A long thin strip is measured across, not along.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from gcs_swarm.coverage.coverage import square_covered_mask
from gcs_swarm.mission.domain import Mission, PathTask, SurveyTask
from gcs_swarm.output.metrics import COVERAGE_SPACING_M, Track

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAX_CELLS = 4_000_000  # coarser grid beyond this (a 50 ha field at 0.35 m), to bound memory


@dataclass(frozen=True)
class Footprint:
    """A sensor's ground footprint: half width (square, p = inf) or radius (disc, p = 2), m."""

    half_width_m: float
    p: float = np.inf


@dataclass(frozen=True)
class CoverageMap:
    """Coverage grid; arrays are (ny, nx), row j at y = origin_y + (j + 0.5) cell_m.

    ``in_field``: cell centre inside the field and outside every exclusion zone;
    ``excluded``: inside the field and inside an exclusion zone;
    ``counts``: distinct vehicles whose footprint covered the cell (0 outside ``in_field``).
    """

    origin_m: FloatArray  # (2,) x, y ENU of the grid's lower-left corner
    cell_m: float
    in_field: BoolArray
    excluded: BoolArray
    counts: NDArray[np.int64]

    @property
    def gaps(self) -> BoolArray:
        """(ny, nx) field cells seen by no vehicle."""
        return self.in_field & (self.counts == 0)

    @property
    def covered_fraction(self) -> float:
        """Share of field cells seen by at least one vehicle (1.0 for an empty field)."""
        n = int(self.in_field.sum())
        return float((self.in_field & (self.counts > 0)).sum() / n) if n else 1.0

    @property
    def gap_area_m2(self) -> float:
        """Total uncovered field area, m^2."""
        return float(self.gaps.sum()) * self.cell_m**2

    @property
    def widest_gap_m(self) -> float:
        """Diameter of the largest disc inside the uncovered field cells, m (module docstring)."""
        return widest_gap_m(self.gaps, self.cell_m)

    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid, for matplotlib's imshow."""
        ny, nx = self.counts.shape
        x0, y0 = float(self.origin_m[0]), float(self.origin_m[1])
        return x0, x0 + nx * self.cell_m, y0, y0 + ny * self.cell_m


def widest_gap_m(gaps: BoolArray, cell_m: float) -> float:
    """Width of the widest uncovered patch in ``gaps`` (True = uncovered), m.

    The grid border counts as covered (a gap along the field edge is bounded by the edge).
    """
    if not gaps.any():
        return 0.0
    rows, cols = np.flatnonzero(gaps.any(axis=1)), np.flatnonzero(gaps.any(axis=0))
    crop = gaps[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]  # the rest is covered anyway
    halves = np.repeat(np.repeat(crop, 2, axis=0), 2, axis=1)
    dist_halves = distance_transform_edt(np.pad(halves, 1, constant_values=False))
    return float(np.max(dist_halves)) * cell_m


def distance_flown_m(track: Track) -> FloatArray:
    """(N,) path length of each vehicle: sum of |Δp| (3D) between consecutive live samples, m."""
    if len(track.t_s) < 2:
        return np.zeros(track.pos_m.shape[1])
    step_m = np.linalg.norm(np.diff(track.pos_m, axis=0), axis=2)
    both_alive = track.alive[1:] & track.alive[:-1]
    return np.asarray(np.where(both_alive, step_m, 0.0).sum(axis=0), dtype=float)


def densified_xy(pos_m: FloatArray, alive: BoolArray, max_step_m: float) -> FloatArray:
    """(K, 2) ground positions of one vehicle's live track, with points inserted so that
    consecutive live samples are at most ``max_step_m`` apart. pos_m (T, 3), alive (T,)."""
    xy = np.asarray(pos_m, dtype=float)[:, :2]
    pts = [xy[alive]]
    if len(xy) >= 2:
        seg = alive[1:] & alive[:-1]
        a, b = xy[:-1][seg], xy[1:][seg]
        n_sub = np.ceil(np.linalg.norm(b - a, axis=1) / max_step_m).astype(int)
        long = n_sub > 1
        if long.any():
            a, b, n_sub = a[long], b[long], n_sub[long]
            seg_idx = np.repeat(np.arange(len(n_sub)), n_sub - 1)
            # fraction k / n for k = 1..n-1 of each long segment
            starts = np.cumsum(n_sub - 1) - (n_sub - 1)
            k = np.arange(len(seg_idx)) - np.repeat(starts, n_sub - 1) + 1
            frac = (k / n_sub[seg_idx])[:, None]
            pts.append(a[seg_idx] + frac * (b[seg_idx] - a[seg_idx]))
    return np.concatenate(pts)


def coverage_map(
    field_m: ArrayLike,
    track: Track,
    footprint: Footprint,
    *,
    exclusions_m: Sequence[ArrayLike] = (),
    cell_m: float = COVERAGE_SPACING_M,
) -> CoverageMap:
    """The coverage grid of a ground polygon ``field_m`` ((k, 2|3), x, y ENU m) by the live
    track's footprints; exclusion polygons are neither counted nor gaps."""
    field = np.asarray(field_m, dtype=float)[:, :2]
    lo, hi = field.min(axis=0), field.max(axis=0)
    span = hi - lo
    cell = max(cell_m, float(np.sqrt(span[0] * span[1] / MAX_CELLS)))
    nx, ny = (max(1, int(np.ceil(s / cell))) for s in span)
    xs = lo[0] + (np.arange(nx) + 0.5) * cell
    ys = lo[1] + (np.arange(ny) + 0.5) * cell
    xx, yy = np.meshgrid(xs, ys)
    inside = shapely.contains_xy(shapely.Polygon(field), xx, yy)
    excluded = np.zeros_like(inside)
    for zone in exclusions_m:
        excluded |= shapely.contains_xy(shapely.Polygon(np.asarray(zone, dtype=float)[:, :2]),
                                        xx, yy)
    excluded &= inside
    in_field = inside & ~excluded
    targets = np.column_stack([xx[in_field], yy[in_field]])
    counts_flat = np.zeros(len(targets), dtype=np.int64)
    if len(targets):
        # a square footprint turns with the heading commanded at each tick (one group of
        # ticks per heading); a disc does not
        angles = track.footprint_angle_rad() if footprint.p == np.inf else np.zeros(len(track.t_s))
        groups = [(float(a), angles == a) for a in np.unique(angles)]
        for i in range(track.pos_m.shape[1]):
            seen = np.zeros(len(targets), dtype=bool)
            for angle, ticks in groups:
                sensors = densified_xy(track.pos_m[:, i], track.alive[:, i] & ticks, cell / 2)
                if len(sensors) == 0:
                    continue
                if footprint.p == np.inf:
                    seen |= square_covered_mask(targets, sensors, footprint.half_width_m, angle)
                    continue
                dist, _ = cKDTree(sensors).query(targets, k=1, p=footprint.p,
                                                 distance_upper_bound=footprint.half_width_m
                                                 * (1 + 1e-12))
                seen |= np.isfinite(dist)
            counts_flat += seen
    counts = np.zeros(in_field.shape, dtype=np.int64)
    counts[in_field] = counts_flat
    return CoverageMap(lo.copy(), cell, in_field, excluded, counts)


FieldSpec = tuple[FloatArray, tuple[FloatArray, ...], Footprint]


def field_footprint(mission: Mission) -> FieldSpec | None:
    """(field, exclusions, footprint) of a task with a ground field, else None.

    survey: the field, its exclusion zones and the camera footprint; path with ``field_m``: the
    field, no exclusions, the vehicles' ``footprint_width_m`` square (or an r_s disc).
    """
    task = mission.task
    if isinstance(task, SurveyTask):
        return (np.asarray(task.field_m, dtype=float), tuple(task.exclusions_m),
                Footprint(task.footprint_width_m / 2))
    if isinstance(task, PathTask) and task.field_m is not None:
        width = mission.vehicles.footprint_width_m
        fp = (Footprint(width / 2) if width is not None
              else Footprint(mission.vehicles.sensing_range_m, p=2.0))
        return np.asarray(task.field_m, dtype=float)[:, :2], (), fp
    return None


def coverage_map_for(mission: Mission, track: Track,
                     cell_m: float = COVERAGE_SPACING_M) -> CoverageMap | None:
    """The coverage map of a mission's field (None for tasks without one)."""
    spec = field_footprint(mission)
    if spec is None:
        return None
    field, exclusions, fp = spec
    return coverage_map(field, track, fp, exclusions_m=exclusions, cell_m=cell_m)
