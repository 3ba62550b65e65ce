"""Benchmark: whole-swarm partition + centroids per tick (`partition_swarm`, want_cells=False).

Regions: a 30 x 20 m rectangle (placed in the plane z = 5) and the U-shaped cross-section of
the paper's sweep volume ([0,10]x[0,5] u [0,2.5]x[5,10] u [7.5,10]x[5,10] in y-z, in the plane
x = 10). Generators: uniform random inside the region, 1 m off the plane. Prints a markdown
table of median milliseconds per call (after warm-up), timeit-style, and which partition
kernels ran (numba, or numpy with GCS_SWARM_NO_JIT=1 or without numba) with their warm-up
time.

    python3 benchmarks/bench_partition.py [--sizes 10 100 1000 10000] [--repeats 200] [--cells]
"""

from __future__ import annotations

import argparse
import os
import timeit

import numpy as np

from gcs_swarm.geometry import jit, warm_up
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import partition_swarm


def rectangle() -> PlanarRegion:
    return PlanarRegion([[0, 0, 5], [30, 0, 5], [30, 20, 5], [0, 20, 5]])


def u_section() -> PlanarRegion:
    yz = [(0, 0), (10, 0), (10, 10), (7.5, 10), (7.5, 5), (2.5, 5), (2.5, 10), (0, 10)]
    return PlanarRegion([[10.0, y, z] for y, z in yz])


def random_inside(region: PlanarRegion, n: int, rng: np.random.Generator) -> np.ndarray:
    lo, hi = region.polygon_b.min(axis=0), region.polygon_b.max(axis=0)
    pts = np.zeros((0, 2))
    while len(pts) < n:
        cand = lo + (hi - lo) * rng.random((2 * n + 8, 2))
        pts = np.vstack([pts, cand[region.contains_b(cand)]])
    return region.to_world(pts[:n]) + region.normal  # 1 m off the plane


def median_ms(fn, repeats: int, min_time_s: float) -> float:
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()  # warm-up and loop size (>= 0.2 s per batch)
    number = max(1, number // 10)
    batches = timer.repeat(repeat=max(repeats // number, 5), number=number)
    return 1e3 * float(np.median(batches)) / number


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 10000])
    parser.add_argument("--repeats", type=int, default=200, help="timed calls per size (about)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cells", action="store_true", help="also time want_cells=True")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    regions = {"rectangle 30x20 m": rectangle(), "U section (sweep)": u_section()}
    modes = [False, True] if args.cells else [False]
    print(f"threads: OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    warm_s = warm_up()
    print(f"partition kernels: {jit.backend()}, warm_up() {1e3 * warm_s:.0f} ms")
    header = "| n | " + " | ".join(
        f"{name}{' + cells' if cells else ''} (ms)" for name in regions for cells in modes
    ) + " |"
    print(header)
    print("|" + "---|" * (1 + len(regions) * len(modes)))
    for n in args.sizes:
        row = [str(n)]
        for region in regions.values():
            pos = random_inside(region, n, rng)
            for cells in modes:
                ms = median_ms(
                    lambda r=region, p=pos, c=cells: partition_swarm(r, p, want_cells=c),
                    args.repeats, 0.2,
                )
                row.append(f"{ms:.3f}")
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
