"""Backend choice for the small-swarm kernel: numba-compiled if numba imports, else numpy.

numba is imported on first use (never by `import gcs_swarm.geometry`); the compiled kernel is
cached on disk (see `_small_nb`), so only the first process after an install or an edit
compiles it (~3 s); later ones load it (~0.3 s plus numba's import). A control loop calls
`warm_up()` before flying so that neither ever happens inside a control tick. Set
GCS_SWARM_NO_JIT=1 to use the numpy kernel (the reference the compiled one is tested against).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.geometry.small import SmallRegion, small_cell_moments

FloatArray = NDArray[np.float64]
KernelResult = tuple[FloatArray, FloatArray, FloatArray, float]
_Compiled = Callable[[FloatArray, FloatArray], KernelResult]

NO_JIT_ENV = "GCS_SWARM_NO_JIT"
_state: dict[str, _Compiled | None] = {}


def _compiled() -> _Compiled | None:
    """The compiled kernel, or None if numba is unavailable or disabled (looked up once)."""
    if "kernel" not in _state:
        kernel: _Compiled | None = None
        if os.environ.get(NO_JIT_ENV, "") not in ("1", "true", "yes"):
            try:
                from gcs_swarm.geometry._small_nb import small_kernel
            except ImportError:  # numba missing or broken (e.g. too old for this numpy)
                small_kernel = None
            kernel = small_kernel
        _state["kernel"] = kernel
    return _state["kernel"]


def small_moments(reg: SmallRegion, pts_b: FloatArray) -> KernelResult:
    """`small.small_cell_moments` by the fastest available backend (same results to
    rounding): (mass (N,) m^2, first moment about each generator (N, 2) m^3, Voronoi edge
    length inside the region (N, N) m, smallest squared generator separation m^2)."""
    kernel = _state["kernel"] if "kernel" in _state else _compiled()
    if kernel is None:
        return small_cell_moments(reg, pts_b)
    # one signature (writable C-contiguous float64: numba types a read-only array apart) so
    # the kernel is compiled once
    if not (pts_b.flags.c_contiguous and pts_b.flags.writeable and pts_b.dtype == np.float64):
        pts_b = np.array(pts_b, dtype=np.float64, order="C")
    return kernel(reg.poly_b, pts_b)


def backend() -> str:
    """"numba" or "numpy": which kernel `small_moments` runs."""
    return "numpy" if _compiled() is None else "numba"


def warm_up() -> float:
    """Import numba and compile or load the small-swarm kernel now (not in the first control
    tick); returns the seconds it took (microseconds once warm or without numba)."""
    t0 = time.perf_counter()
    square = SmallRegion(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    small_moments(square, np.array([[0.25, 0.5], [0.75, 0.5]]))
    return time.perf_counter() - t0
