"""The ground covered so far, for the live page: a grid that grows as the trajectory log does.

The same footprints as the run's coverage map (`gcs_swarm.output.coverage_map`): a survey's
camera square, a path task's ``footprint_width`` square (or an r_s disc), turned with the
commanded heading; between two consecutive ticks of a vehicle the track is densified to half
a cell, so the map shows the swept footprint. A task without a ground field is drawn over the
top view of everything F(t) visits (its bounding box grown by r_s) with r_s discs.

The grid is coarser than the final map's 0.25 m when the field is large (at most `MAX_CELLS`
cells), so that the page gets it cheaply; the final map in the run's outputs is the exact one.
`update` reads only the ticks logged since the last call (`TickRows.ticks_from`): the
trajectory log stays the one record of where the vehicles were.
"""

from __future__ import annotations

import base64
import bisect
import math
from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import NDArray

from gcs_swarm.coordinator.session import TickRows
from gcs_swarm.coverage.coverage import covered_mask, square_covered_mask
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.mission.domain import Mission
from gcs_swarm.output.coverage_map import Footprint, densified_xy, field_footprint
from gcs_swarm.output.metrics import COVERAGE_SPACING_M

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAX_CELLS = 65_536  # 8 KiB of bits per coverage message (256 x 256)
TASK_SAMPLES = 100  # F(t) samples over the task for the bounding box of a field-less task


class LiveCoverage:
    """A coverage grid over the mission's ground (module docstring).

    Cell (j, i) is centred at ``origin_m + ((i + 0.5) cell_m, (j + 0.5) cell_m)`` (x east,
    y north, mission frame, m); ``covered`` is True where some footprint saw the centre.
    ``version`` counts the updates that covered new cells.
    """

    def __init__(self, outline_m: FloatArray, exclusions_m: Sequence[FloatArray],
                 footprint: Footprint, *, cell_m: float = COVERAGE_SPACING_M) -> None:
        outline = np.asarray(outline_m, dtype=float)[:, :2]
        lo, hi = outline.min(axis=0), outline.max(axis=0)
        span = np.maximum(hi - lo, 1e-9)
        self.cell_m = max(cell_m, float(math.sqrt(span[0] * span[1] / MAX_CELLS)))
        self.nx, self.ny = (max(1, math.ceil(s / self.cell_m)) for s in span)
        self.origin_m = lo
        self.footprint = footprint
        xs = lo[0] + (np.arange(self.nx) + 0.5) * self.cell_m
        ys = lo[1] + (np.arange(self.ny) + 0.5) * self.cell_m
        self._xx, self._yy = np.meshgrid(xs, ys)
        inside = shapely.contains_xy(shapely.Polygon(outline), self._xx, self._yy)
        for zone in exclusions_m:
            inside &= ~shapely.contains_xy(
                shapely.Polygon(np.asarray(zone, dtype=float)[:, :2]), self._xx, self._yy)
        self.in_field: BoolArray = inside
        self.covered: BoolArray = np.zeros_like(inside)
        self.version = 0
        self._next_tick = 0
        #: per vehicle: (tick index, x, y) of its latest logged position
        self._last: dict[int, tuple[int, FloatArray]] = {}

    @classmethod
    def for_mission(cls, mission: Mission, motion: RegionMotion) -> LiveCoverage:
        """The grid of a mission's field and footprint; for a task without a ground field,
        F(t)'s top view over the task, grown by the sensing range, with r_s discs."""
        spec = field_footprint(mission)
        if spec is not None:
            field, exclusions, fp = spec
            return cls(field, exclusions, fp)
        r_s = mission.vehicles.sensing_range_m
        end = motion.end_s if motion.end_s is not None else mission.duration_s
        pts = np.vstack([motion.region_at(float(t)).vertices_m[:, :2]
                         for t in np.linspace(0.0, max(float(end), 0.0), TASK_SAMPLES)])
        lo, hi = pts.min(axis=0) - r_s, pts.max(axis=0) + r_s
        box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        return cls(box, (), Footprint(r_s, p=2.0))

    # ---- reading ---------------------------------------------------------------------------

    @property
    def covered_m2(self) -> float:
        """Ground area seen so far (field cells only), m^2."""
        return float((self.covered & self.in_field).sum()) * self.cell_m**2

    @property
    def fraction(self) -> float:
        """Share of the field's cells seen so far (1.0 for an empty field)."""
        n = int(self.in_field.sum())
        return float((self.covered & self.in_field).sum() / n) if n else 1.0

    def grid_json(self) -> dict[str, object]:
        """The grid's geometry and its field cells (bits, row-major from the south-west
        corner, base64), for the page's scene."""
        return {"origin_m": [round(float(v), 3) for v in self.origin_m],
                "cell_m": round(self.cell_m, 6), "nx": self.nx, "ny": self.ny,
                "in_field": _bits(self.in_field)}

    def covered_json(self) -> dict[str, object]:
        """The covered cells (bits as ``grid_json``'s) and the version they are."""
        return {"version": self.version, "bits": _bits(self.covered & self.in_field)}

    # ---- growing ---------------------------------------------------------------------------

    def update(self, rows: TickRows, yaw_changes: Sequence[tuple[float, float]] = ()) -> bool:
        """Cover what the ticks logged since the last call swept; ``yaw_changes``: (task s,
        commanded heading ENU rad) from the session, which turn a square footprint. True if
        new cells were covered."""
        ticks = rows.ticks_from(self._next_tick)
        if not ticks:
            return False
        first = self._next_tick
        self._next_tick += len(ticks)
        change_t = [t for t, _ in yaw_changes]
        # per (vehicle, footprint angle): the positions of consecutive ticks, in order
        tracks: dict[tuple[int, float], list[FloatArray]] = {}
        for k, (t_s, ids, pos, _vel) in enumerate(ticks, start=first):
            i = bisect.bisect_right(change_t, t_s + 1e-9) - 1
            angle = (yaw_changes[i][1] - math.pi / 2) if i >= 0 else 0.0
            for row, sid in enumerate(ids):
                xy = pos[row, :2]
                last = self._last.get(sid)
                key = (sid, angle)
                track = tracks.get(key)
                if track is None:
                    track = tracks[key] = []
                    if last is not None and last[0] == k - 1:  # join the previous tick's
                        track.append(last[1])
                track.append(xy)
                self._last[sid] = (k, xy)
        grew = False
        for (_sid, angle), track in tracks.items():
            pts = np.asarray(track, dtype=float)
            sensors = densified_xy(np.column_stack([pts, np.zeros(len(pts))]),
                                   np.ones(len(pts), dtype=bool), self.cell_m / 2)
            grew |= self._cover(sensors, angle)
        if grew:
            self.version += 1
        return grew

    def _cover(self, sensors_xy: FloatArray, angle_rad: float) -> bool:
        """Mark the cells within the footprint of any of ``sensors_xy`` (K, 2)."""
        fp = self.footprint
        reach = fp.half_width_m * (math.sqrt(2.0) if fp.p == np.inf else 1.0)
        lo = sensors_xy.min(axis=0) - reach - self.origin_m
        hi = sensors_xy.max(axis=0) + reach - self.origin_m
        i0, j0 = (max(0, int(v // self.cell_m)) for v in lo)
        i1, j1 = min(self.nx, int(hi[0] // self.cell_m) + 1), min(self.ny,
                                                                  int(hi[1] // self.cell_m) + 1)
        if i0 >= i1 or j0 >= j1:
            return False
        window = (slice(j0, j1), slice(i0, i1))
        todo = self.in_field[window] & ~self.covered[window]
        if not todo.any():
            return False
        targets = np.column_stack([self._xx[window][todo], self._yy[window][todo]])
        if fp.p == np.inf:
            seen = square_covered_mask(targets, sensors_xy, fp.half_width_m, angle_rad)
        else:
            seen = covered_mask(targets, sensors_xy, fp.half_width_m, p=fp.p)
        if not seen.any():
            return False
        sub = self.covered[window].copy()  # contiguous: its ravel() is a view
        sub.ravel()[np.flatnonzero(todo.ravel())[seen]] = True
        self.covered[window] = sub
        return True


def _bits(mask: BoolArray) -> str:
    """A boolean grid as base64 of its row-major bits (most significant bit first)."""
    return base64.b64encode(np.packbits(mask.ravel()).tobytes()).decode("ascii")
