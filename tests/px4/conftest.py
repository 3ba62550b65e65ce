"""Fixtures of the real-PX4 tests: the SITL folder named by $GCS_SWARM_PX4_SITL (tests marked
``px4`` skip with a reason when it is unset) and a private network namespace per test."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from sitl import ENV_VAR, Netns, check_sitl_dir, sitl_dir_from_env


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("px4") is not None and sitl_dir_from_env() is None:
        pytest.skip(f"real PX4 SITL not configured: set {ENV_VAR} to a PX4 SITL folder "
                    "(start.sh, stop.sh, bin/px4; see README, 'Tests on real PX4')")


@pytest.fixture
def px4_sitl() -> Path:
    """The PX4 SITL folder (a misconfigured variable fails: the user asked for these tests)."""
    path = sitl_dir_from_env()
    assert path is not None
    problem = check_sitl_dir(path)
    assert problem is None, problem
    return path.resolve()


@pytest.fixture
def netns(tmp_path: Path) -> Iterator[Netns]:
    """A private network + mount namespace; everything started in it is stopped afterwards."""
    if os.geteuid() != 0:
        pytest.skip("needs root for unshare -n / mount (a private network namespace)")
    ns = Netns(tmp_path / "ns")
    try:
        yield ns
    finally:
        ns.close()
