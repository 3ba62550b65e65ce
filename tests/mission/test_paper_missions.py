"""The paper's section-6.1 missions load into the domain values the paper states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs_swarm.mission.domain import BarrierTask, Box, Mission, SweepTask
from gcs_swarm.mission.loader import load_mission

PAPER = Path(__file__).resolve().parents[2] / "missions" / "paper"
BARRIER_B = [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]
# S1, S2, S3 of section 6.1 as (min, max) corners.
SWEEP_S = [
    ([10, 0, 0], [60, 10, 5]),
    ([10, 0, 5], [60, 2.5, 10]),
    ([10, 7.5, 5], [60, 10, 10]),
]


def _load(stem: str) -> Mission:
    return load_mission(PAPER / f"{stem}.yaml")


def _check_team(mission: Mission) -> None:
    team = mission.vehicles
    assert team.count == 20
    assert team.initial_positions_m.shape == (20, 3)
    assert np.all(team.initial_positions_m >= [0, 0, 0])
    assert np.all(team.initial_positions_m <= [4, 4, 2])
    assert team.comm_range_m > team.sensing_range_m
    assert mission.control.rate_hz == 20.0
    assert mission.frame == "local"


@pytest.mark.parametrize(
    ("stem", "law", "gains"),
    [
        ("case1-barrier-linear", "linear", (0.3, 0.3, 0.3)),
        ("case2-barrier-bounded", "bounded", (2.5, 0.5, 0.5)),
    ],
)
def test_barrier_cases(stem: str, law: str, gains: tuple[float, float, float]) -> None:
    mission = _load(stem)
    _check_team(mission)
    assert mission.name == stem
    assert mission.control.law == law
    assert mission.control.gain_diag == gains
    assert isinstance(mission.task, BarrierTask)
    np.testing.assert_array_equal(mission.task.vertices_m, BARRIER_B)
    assert mission.failures == ()
    assert mission.connections == ()


def test_case2_speed_bound_is_the_papers_2_6_m_s() -> None:
    mission = _load("case2-barrier-bounded")
    bound_m_s = float(np.linalg.norm(mission.control.gain_diag))  # eq. 18
    assert bound_m_s == pytest.approx(2.598, abs=1e-3)
    assert bound_m_s <= mission.vehicles.max_speed_m_s == 2.6
    assert mission.control.gamma >= 1.0  # tanh saturates far from the barrier


def test_case1_linear_speed_limit_is_generous() -> None:
    mission = _load("case1-barrier-linear")
    # |u| = 0.3 |C - p| is at most 0.3 * |(20, 10, 10) - (0, 0, 0)| at the start.
    worst_start_error_m = float(np.linalg.norm([20, 10, 10]))
    assert mission.vehicles.max_speed_m_s >= 0.3 * worst_start_error_m


@pytest.mark.parametrize(
    ("stem", "law", "gains"),
    [
        ("case3-sweep-linear", "linear", (0.3, 0.3, 0.3)),
        ("case4-sweep-bounded", "bounded", (2.5, 0.5, 0.5)),
    ],
)
def test_sweep_cases(stem: str, law: str, gains: tuple[float, float, float]) -> None:
    mission = _load(stem)
    _check_team(mission)
    assert mission.control.law == law
    assert mission.control.gain_diag == gains
    task = mission.task
    assert isinstance(task, SweepTask)
    assert task.axis == "x"
    assert task.speed_m_s == 1.5
    assert (task.start_m, task.end_m) == (10.0, 60.0)
    assert task.direction == 1.0
    assert len(task.volume) == 3
    for piece, (low, high) in zip(task.volume, SWEEP_S, strict=True):
        assert isinstance(piece, Box)
        np.testing.assert_array_equal(piece.min_m, low)
        np.testing.assert_array_equal(piece.max_m, high)
    # Long enough for the 50 m sweep at g0 plus settling.
    assert mission.duration_s > (task.end_m - task.start_m) / task.speed_m_s + 10


def test_paper_cases_share_start_positions() -> None:
    starts = [_load(s).vehicles.initial_positions_m for s in (
        "case1-barrier-linear", "case2-barrier-bounded", "case3-sweep-linear",
        "case4-sweep-bounded",
    )]
    for other in starts[1:]:
        np.testing.assert_array_equal(other, starts[0])


def test_domain_arrays_are_read_only() -> None:
    mission = _load("case2-barrier-bounded")
    with pytest.raises(ValueError):
        mission.vehicles.initial_positions_m[0, 0] = 1.0
    assert isinstance(mission.task, BarrierTask)
    with pytest.raises(ValueError):
        mission.task.vertices_m[0, 0] = 1.0
