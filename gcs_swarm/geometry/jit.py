"""Backend choice for the partition kernels: numba-compiled if numba imports, else numpy.

Two sets: the small-swarm kernel (`small`, n <= SMALL_N, compiled in `_small_nb`) and the
general path's pairs, edge extents and cell moments (`pairs`, `moments`, compiled in
`_general_nb`). numba is imported on first use (never by `import gcs_swarm.geometry`); the
compiled kernels are cached on disk (see `_nb_cache`), so only the first process after an
install or an edit compiles them (seconds); later ones load them (~0.5 s plus numba's import).
A control loop calls `warm_up()` before flying so that neither ever happens inside a control
tick. Set GCS_SWARM_NO_JIT=1 to use the numpy kernels (the references the compiled ones are
tested against).
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.geometry.moments import cell_moments
from gcs_swarm.geometry.pairs import DelaunayCache, EdgeSet, voronoi_edges
from gcs_swarm.geometry.small import SmallRegion, small_cell_moments

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
KernelResult = tuple[FloatArray, FloatArray, FloatArray, float]
MomentsResult = tuple[FloatArray, FloatArray, NDArray[np.bool_]]
_Compiled = Callable[[FloatArray, FloatArray], KernelResult]

NO_JIT_ENV = "GCS_SWARM_NO_JIT"
_state: dict[str, Any] = {}


def _jit_enabled() -> bool:
    return os.environ.get(NO_JIT_ENV, "") not in ("1", "true", "yes")


def _compiled() -> _Compiled | None:
    """The compiled small kernel, or None if numba is unavailable or disabled (looked up
    once)."""
    if "kernel" not in _state:
        kernel: _Compiled | None = None
        if _jit_enabled():
            try:
                from gcs_swarm.geometry._small_nb import small_kernel
            except ImportError:  # numba missing or broken (e.g. too old for this numpy)
                small_kernel = None
            kernel = small_kernel
        _state["kernel"] = kernel
    return _state["kernel"]


def _general() -> Any:
    """The `_general_nb` module (its three compiled kernels), or None (looked up once)."""
    if "general" not in _state:
        module: Any = None
        if _jit_enabled():
            try:
                module = importlib.import_module("gcs_swarm.geometry._general_nb")
            except ImportError:  # numba missing or broken
                module = None
        _state["general"] = module
    return _state["general"]


def _c_float(a: FloatArray) -> FloatArray:
    """a as a writable C-contiguous float64 array (one numba signature per kernel)."""
    if a.flags.c_contiguous and a.flags.writeable and a.dtype == np.float64:
        return a
    return np.array(a, dtype=np.float64, order="C")


def _c_int(a: IntArray) -> IntArray:
    if a.flags.c_contiguous and a.flags.writeable and a.dtype == np.intp:
        return a
    return np.array(a, dtype=np.intp, order="C")


def general_edges(pts_b: FloatArray, cache: DelaunayCache | None = None) -> EdgeSet:
    """`pairs.voronoi_edges(pts_b)` by the fastest available backend. ``cache``: the last
    triangulation, repaired by the compiled kernel when it still fits (numpy backend:
    Qhull every time, the cache unused)."""
    nb = _general()
    if nb is None:
        return voronoi_edges(pts_b)
    pts_b = _c_float(pts_b)

    def pairs_fn(simp: NDArray[np.intc], nbr: NDArray[np.intc]) -> tuple[
            IntArray, IntArray, IntArray]:
        result: tuple[IntArray, IntArray, IntArray] = nb.pairs_kernel(
            np.ascontiguousarray(simp, dtype=np.intc), np.ascontiguousarray(nbr, dtype=np.intc))
        return result

    def arrays_fn(pts: FloatArray, i: IntArray, j: IntArray, cand: IntArray) -> Any:
        return nb.edges_kernel(pts, _c_int(i), _c_int(j), _c_int(cand))

    return voronoi_edges(pts_b, pairs_fn, arrays_fn, cache, nb.repair_kernel)


def general_moments(
    poly_b: FloatArray, pts_b: FloatArray, edges: EdgeSet, min_edge_len_m: float
) -> MomentsResult:
    """`moments.cell_moments` by the fastest available backend (same results to rounding)."""
    nb = _general()
    if nb is None:
        return cell_moments(poly_b, pts_b, edges, min_edge_len_m)
    result: MomentsResult = nb.moments_kernel(
        _c_float(poly_b), _c_float(pts_b), _c_int(edges.i), _c_int(edges.j),
        _c_float(edges.mid), _c_float(edges.tan), _c_float(edges.s_lo), _c_float(edges.s_hi),
        float(min_edge_len_m),
    )
    return result


def small_moments(reg: SmallRegion, pts_b: FloatArray) -> KernelResult:
    """`small.small_cell_moments` by the fastest available backend (same results to
    rounding): (mass (N,) m^2, first moment about each generator (N, 2) m^3, Voronoi edge
    length inside the region (N, N) m, smallest squared generator separation m^2)."""
    kernel = _state["kernel"] if "kernel" in _state else _compiled()
    if kernel is None:
        return small_cell_moments(reg, pts_b)
    # one signature (writable C-contiguous float64: numba types a read-only array apart) so
    # the kernel is compiled once
    return kernel(reg.poly_b, _c_float(pts_b))


def backend() -> str:
    """"numba" or "numpy": which kernels `small_moments` and `general_*` run."""
    return "numpy" if _compiled() is None or _general() is None else "numba"


def warm_up() -> float:
    """Import numba and compile or load every kernel now (not in the first control tick);
    returns the seconds it took (microseconds once warm or without numba)."""
    t0 = time.perf_counter()
    poly = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    small_moments(SmallRegion(poly), np.array([[0.25, 0.5], [0.75, 0.5]]))
    grid = np.linspace(0.1, 0.9, 4)
    pts = np.column_stack([np.repeat(grid, 4), np.tile(grid, 4)])  # n > SMALL_N
    pts = pts + 0.01 * np.sin(np.arange(16.0))[:, None]  # not cocircular
    general_moments(poly, pts, general_edges(pts), 0.0)
    cache = DelaunayCache()
    general_edges(pts, cache)
    general_edges(pts, cache)  # the repair kernel
    return time.perf_counter() - t0
