"""Ground coverage map on synthetic tracks: strips, overlaps, gaps, exclusions, distance."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from gcs_swarm.output.coverage_map import Footprint, coverage_map, distance_flown_m
from gcs_swarm.output.metrics import Track

FIELD = np.array([[0, 0], [20, 0], [20, 10], [0, 10]], float)  # 20 x 10 m
CELL = 0.25


def lanes_track(lanes: list[list[tuple[float, float]]], z_m: float = 5.0,
                samples: int = 5) -> Track:
    """One vehicle per lane; each flies its polyline of (x, y) corners with ``samples`` points
    per leg (sparse on purpose: the map must not depend on the logging rate)."""
    paths = []
    for corners in lanes:
        pts = [np.linspace(a, b, samples, endpoint=False)
               for a, b in pairwise(corners)]
        paths.append(np.vstack([*pts, np.asarray(corners[-1:], float)]))
    t_len = max(len(p) for p in paths)
    pos = np.zeros((t_len, len(lanes), 3))
    for i, p in enumerate(paths):
        pos[:, i, :2] = np.vstack([p, np.repeat(p[-1:], t_len - len(p), axis=0)])
    pos[:, :, 2] = z_m
    return Track(np.arange(t_len, dtype=float), pos, np.zeros_like(pos),
                 np.ones((t_len, len(lanes)), dtype=bool))


def rows_with(counts: np.ndarray, value: int) -> np.ndarray:
    """Indices of grid rows whose every cell has count ``value``."""
    return np.flatnonzero((counts == value).all(axis=1))


def test_single_straight_pass_covers_exactly_its_strip() -> None:
    # Footprint 3 m centred on y = 5.1: covers y in [3.6, 6.6], i.e. cell rows 14..25
    # (centres 3.625..6.375); the pass runs past both ends of the field.
    track = lanes_track([[(-2.0, 5.1), (22.0, 5.1)]])
    cmap = coverage_map(FIELD, track, Footprint(1.5), cell_m=CELL)
    assert cmap.counts.shape == (40, 80)
    assert cmap.in_field.all()
    assert list(rows_with(cmap.counts, 1)) == list(range(14, 26))
    assert list(rows_with(cmap.counts, 0)) == [*range(14), *range(26, 40)]
    assert cmap.covered_fraction == pytest.approx(12 / 40)
    # The uncovered bands are 3.6 m (below) and 3.4 m (above) wide.
    assert abs(cmap.widest_gap_m - 3.6) <= CELL


def test_overlapping_passes_count_two_and_revisits_count_once() -> None:
    # Vehicle 1 covers y in [2.5, 5.5] twice (out and back), vehicle 2 covers [4.5, 7.5].
    track = lanes_track([[(-2.0, 4.0), (22.0, 4.0), (-2.0, 4.0)], [(-2.0, 6.0), (22.0, 6.0)]])
    cmap = coverage_map(FIELD, track, Footprint(1.5), cell_m=CELL)
    assert list(rows_with(cmap.counts, 2)) == list(range(18, 22))  # centres 4.625..5.375
    assert list(rows_with(cmap.counts, 1)) == [*range(10, 18), *range(22, 30)]
    assert cmap.counts.max() == 2


def test_gap_of_known_width_is_found_and_measured() -> None:
    # Footprint 3 m at y = 1.4 and y = 8.6: [-0.1, 2.9] and [7.1, 10.1]; gap 4.2 m across.
    track = lanes_track([[(-2.0, 1.4), (22.0, 1.4)], [(-2.0, 8.6), (22.0, 8.6)]])
    cmap = coverage_map(FIELD, track, Footprint(1.5), cell_m=CELL)
    assert abs(cmap.widest_gap_m - 4.2) <= CELL
    assert cmap.gap_area_m2 == pytest.approx(4.2 * 20, abs=CELL * 20)
    assert list(rows_with(cmap.gaps, True)) == list(range(12, 28))  # centres 3.125..6.875


def test_small_square_hole_width() -> None:
    # Full coverage except a 2 x 2 m hole: a vehicle lawn-mows around it (4 m footprint).
    track = lanes_track([[(-2.0, 2.0), (22.0, 2.0)], [(-2.0, 8.0), (22.0, 8.0)],
                         [(-2.0, 5.0), (7.0, 5.0)], [(13.0, 5.0), (22.0, 5.0)]])
    cmap = coverage_map(FIELD, track, Footprint(2.0), cell_m=CELL)
    assert cmap.gap_area_m2 == pytest.approx(2.0 * 2.0)  # x in [9, 11], y in [4, 6]
    assert abs(cmap.widest_gap_m - 2.0) <= CELL


def test_exclusion_cells_are_never_gaps() -> None:
    pond = np.array([[8, 3], [12, 3], [12, 7], [8, 7]], float)
    # Covers everything but the pond: lanes at y = 1.5 and 8.5 (4 m footprint), and two
    # half-lanes at y = 5 stopping 2 m short of the pond on either side.
    track = lanes_track([[(-2.0, 1.5), (22.0, 1.5)], [(-2.0, 8.5), (22.0, 8.5)],
                         [(-2.0, 5.0), (6.0, 5.0)], [(14.0, 5.0), (22.0, 5.0)]])
    cmap = coverage_map(FIELD, track, Footprint(2.0), exclusions_m=[pond], cell_m=CELL)
    assert cmap.excluded.sum() == 16 * 16
    assert not (cmap.in_field & cmap.excluded).any()
    assert not cmap.gaps.any()
    assert cmap.widest_gap_m == 0.0 and cmap.covered_fraction == 1.0
    # Nobody flying: every field cell is a gap, still none in the pond.
    idle = Track(track.t_s, track.pos_m, track.vel_m_s, np.zeros_like(track.alive))
    empty = coverage_map(FIELD, idle, Footprint(2.0), exclusions_m=[pond], cell_m=CELL)
    assert empty.gaps.sum() == 40 * 80 - 16 * 16
    assert not (empty.gaps & empty.excluded).any()


def test_dead_vehicle_sees_nothing_and_disc_footprint() -> None:
    track = lanes_track([[(-2.0, 5.0), (22.0, 5.0)]])
    dead = Track(track.t_s, track.pos_m, track.vel_m_s, np.zeros_like(track.alive))
    assert coverage_map(FIELD, dead, Footprint(1.5)).counts.sum() == 0
    # Hovering at the field centre: a 4 m square covers 16 m^2, a 2 m disc ~ pi r^2.
    hover = lanes_track([[(10.0, 5.0), (10.0, 5.0)]])
    square = coverage_map(FIELD, hover, Footprint(2.0), cell_m=CELL)
    assert square.counts.sum() * CELL**2 == pytest.approx(16.0)
    disc = coverage_map(FIELD, hover, Footprint(2.0, p=2.0), cell_m=CELL)
    assert disc.counts.sum() * CELL**2 == pytest.approx(np.pi * 4.0, rel=0.05)


def test_distance_flown_on_a_known_path_live_samples_only() -> None:
    corners = np.array([[0, 0, 0], [3, 0, 0], [3, 4, 0], [3, 4, 12]], float)
    pos = np.zeros((4, 2, 3))
    pos[:, 0] = corners
    pos[:, 1] = corners * 2
    alive = np.ones((4, 2), dtype=bool)
    alive[2:, 1] = False  # vehicle 2 lost after its first leg (6 m)
    track = Track(np.arange(4.0), pos, np.zeros_like(pos), alive)
    assert distance_flown_m(track) == pytest.approx([19.0, 6.0])
