"""Fixtures of the geometry tests."""

from __future__ import annotations

import pytest

from gcs_swarm.geometry import jit, warm_up


@pytest.fixture(scope="module")
def jit_ready() -> None:
    """The numba kernels, compiled or loaded. numba is a dependency, so a failing import is
    an error; only GCS_SWARM_NO_JIT=1 (the numpy kernels by choice) skips."""
    if not jit._jit_enabled():
        pytest.skip(f"{jit.NO_JIT_ENV} is set: the numpy kernels run instead")
    import numba  # noqa: F401  (fails the test when the dependency is missing)

    warm_up()
