"""F(t) in stages (a survey re-planned mid-task): which stage answers when, on which clock."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_swarm.coverage.motion import WaypointPath
from gcs_swarm.coverage.staged import StagedMotion
from gcs_swarm.geometry.region import PlanarRegion

SQUARE = PlanarRegion([[0, 0, 2], [2, 0, 2], [2, 2, 2], [0, 2, 2]])


def _east(speed: float = 1.0) -> WaypointPath:
    """The square moving 100 m east at ``speed`` (instant acceleration)."""
    return WaypointPath(SQUARE, np.array([[1, 1, 2], [101, 1, 2]], dtype=float), speed, np.inf)


def _north() -> WaypointPath:
    return WaypointPath(SQUARE, np.array([[1, 1, 2], [1, 101, 2]], dtype=float), 1.0, np.inf)


def centre(motion: StagedMotion, t_s: float) -> np.ndarray:
    return motion.region_at(t_s).vertices_m.mean(axis=0)


def test_a_later_stage_takes_over_at_its_time_and_not_before() -> None:
    staged = StagedMotion(_east())
    staged.append(10.0, _north())
    assert centre(staged, 9.5) == pytest.approx([10.5, 1.0, 2.0])
    assert centre(staged, 30.0) == pytest.approx([1.0, 31.0, 2.0])
    assert staged.velocity_of(9.5, [[0, 0, 2]])[0] == pytest.approx([1, 0, 0])
    assert staged.velocity_of(30.0, [[0, 0, 2]])[0] == pytest.approx([0, 1, 0])
    assert staged.end_s == pytest.approx(100.0)


def test_a_hold_keeps_f_still_and_the_next_stage_runs_on_the_shifted_clock() -> None:
    first = _east()
    staged = StagedMotion(first)
    staged.hold(20.0)
    assert staged.end_s is None  # nothing is known about the end while F is held
    held = centre(staged, 20.0)
    for t in (20.0, 22.5, 24.9):
        assert centre(staged, t) == pytest.approx(held)
        assert staged.velocity_of(t, [[5, 1, 2], [6, 1, 2]]) == pytest.approx(np.zeros((2, 3)))
    # resume the first plan after a 5 s hold: it goes on from where it stopped
    staged.append(25.0, first, offset_s=5.0)
    assert centre(staged, 25.0) == pytest.approx(held)
    assert centre(staged, 35.0) == pytest.approx(held + np.array([10.0, 0.0, 0.0]))
    assert staged.end_s == pytest.approx(105.0)
    assert staged.max_speed_m_s == pytest.approx(1.0)


def test_stages_must_come_in_time_order() -> None:
    staged = StagedMotion(_east())
    staged.append(10.0, _north())
    with pytest.raises(ValueError, match="before the last one"):
        staged.append(5.0, _east())
