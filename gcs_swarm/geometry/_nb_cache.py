"""numba compilation with an on-disk cache wherever one can be written (imports numba)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import Any

from numba import njit
from numba.core import config


def njit_cached(fn: Callable[..., Any]) -> Any:
    """fn as an njit dispatcher (nogil), cached on disk: next to its module if that is
    writable, else in numba's user-wide cache (or NUMBA_CACHE_DIR if set); if no location is
    writable, in a per-user directory under the system temp dir, and failing that, without a
    disk cache. error_model="numpy": x / 0 gives inf (as numpy does), never raises."""
    try:
        return njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        pass
    saved = config.CACHE_DIR  # type: ignore[attr-defined]  # set at run time from the env
    try:
        # read when the locator is chosen, i.e. inside njit(cache=True)
        tmp = os.path.join(tempfile.gettempdir(), f"gcs_swarm-numba-{os.getuid()}")
        config.CACHE_DIR = tmp  # type: ignore[attr-defined]
        return njit(cache=True, nogil=True, error_model="numpy")(fn)
    except (RuntimeError, OSError):
        return njit(nogil=True, error_model="numpy")(fn)
    finally:
        config.CACHE_DIR = saved  # type: ignore[attr-defined]
