"""Issue 16: detailed boundaries (thousands of vertices, as surveyed or traced) load, check
and plan in bounded memory; nothing on the way builds an (n, n) array."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import shapely

from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.polygon_words import polygon_problem

BENCH = Path(__file__).parents[2] / "benchmarks" / "bench_planner.py"
# issue 16's target is 500 MB at 20 000 vertices (before: 23 GB); the bound asserted is
# twice that, generous on purpose (a memory test, not a benchmark)
PEAK_RSS_BOUND_MB = 1000.0
LIMIT_BYTES = 3 * 1024**3  # the child cannot take the machine down if it regresses


def _case(n_vertices: int) -> dict:
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))

    done = subprocess.run([sys.executable, str(BENCH), "--one", str(n_vertices), "10"],
                          capture_output=True, text=True, timeout=600, preexec_fn=limit,
                          check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def test_a_20000_vertex_field_loads_and_plans_in_bounded_memory_with_the_same_lanes() -> None:
    detailed, plain = _case(20_000), _case(100)  # the same 10 ha field, 3 cm jitter
    assert detailed["peak_rss_mb"] <= PEAK_RSS_BOUND_MB, detailed
    assert detailed["gap_free"] is True
    # simplified within 0.1 m: the lanes of the 100-vertex outline of the same field
    assert detailed["lanes"] == plain["lanes"]
    assert abs(detailed["duration_s"] - plain["duration_s"]) <= 0.02 * plain["duration_s"]


def _circle(n: int, radius_m: float = 100.0) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return radius_m * np.column_stack([np.cos(t), np.sin(t)])


def test_a_40000_vertex_region_is_checked_without_a_pairwise_array() -> None:
    pts = _circle(40_000)
    tracemalloc.start()
    region = PlanarRegion(np.column_stack([pts, np.full(len(pts), 5.0)]))
    _, peak_b = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # a 40 000-gon's area is the circle's to (2 pi / n)^2 / 6 = 4e-9 relative
    assert abs(region.area_m2 - np.pi * 100.0**2) < 1e-6 * np.pi * 100.0**2
    # (n, n, 3) float64 distances were 38 GB here; the outline itself is ~1 MB
    assert peak_b < 200 * 1024**2


def _legs(corners: list[tuple[float, float]], counts: list[int]) -> np.ndarray:
    """An outline through ``corners`` with counts[k] vertices on leg k (its start included)."""
    out = []
    for k, m in enumerate(counts):
        a, b = np.array(corners[k]), np.array(corners[(k + 1) % len(corners)])
        out.append(a + np.linspace(0.0, 1.0, m, endpoint=False)[:, None] * (b - a))
    return np.vstack(out)


def test_crossing_edges_of_a_detailed_outline_are_named() -> None:
    # a 20 000-vertex bow tie: its first and third legs cross at (50, 50), between vertices
    pts = _legs([(0, 0), (100, 100), (100, 0), (0, 100)], [5001, 4999, 5001, 4999])
    # the oracle: only edges passing within 1 m of the crossing can meet there
    near = [i for i in range(len(pts))
            if np.linalg.norm((pts[i] + pts[(i + 1) % len(pts)]) / 2 - 50.0) < 1.0]
    segs = {i: shapely.LineString([pts[i], pts[(i + 1) % len(pts)]]) for i in near}
    i, j = min((i, j) for i in near for j in near if j >= i + 2 and segs[i].intersects(segs[j]))
    problem = polygon_problem(pts)
    assert problem is not None
    assert f"edges {i + 1}-{i + 2} and {j + 1}-{j + 2} cross" in problem, ((i, j), problem)
    square = _legs([(0, 0), (100, 0), (100, 100), (0, 100)], [5000] * 4)
    square[3] = square[2] + 0.004  # 4 mm from vertex 3: one vertex given twice
    assert polygon_problem(square) == "vertex 4 repeats vertex 3"
