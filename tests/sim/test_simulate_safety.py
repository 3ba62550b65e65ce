"""Issue 16: `simulate` keeps u_max (vehicles.max_speed) as `fly` does, and a separation below
d_c is flagged in summary.json and on the terminal."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcs_swarm.app import run_simulate
from gcs_swarm.coverage.control import control_input
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.sim.kinematic import simulate

CASE1 = Path(__file__).parents[2] / "missions" / "paper" / "case1-barrier-linear.yaml"


def _case1(tmp_path: Path, max_speed_m_s: float, duration_s: float = 10.0) -> Path:
    text = CASE1.read_text().replace("max_speed: 8.0", f"max_speed: {max_speed_m_s}")
    text = text.replace("duration: 250", f"duration: {duration_s:g}")
    path = tmp_path / "case1.yaml"
    path.write_text(text)
    return path


def test_simulate_never_exceeds_max_speed(tmp_path) -> None:
    mission = load_mission(str(_case1(tmp_path, 3.0)))
    result = simulate(mission)
    speed = np.linalg.norm(result.vel_m_s, axis=2)
    # the linear law alone asks for ~0.3 x 18 m = 5.4 m/s at the start: the clamp is tested
    first = control_input(mission.control, result.centroid_m[0], result.pos_m[0],
                          mission.vehicles.comm_range_m)
    assert np.linalg.norm(first, axis=1).max() > 3.0
    assert speed.max() <= 3.0 + 1e-9  # u_max, to float round-off of the row scaling


def test_a_separation_below_d_c_is_flagged(tmp_path, capsys) -> None:
    # the linear law has no repulsion: 20 vehicles from a 4 m box drawn to a 10 m barrier
    path = _case1(tmp_path, 8.0, 30.0)
    d_c = load_mission(str(path)).control.repulsion_distance_m
    code = run_simulate(str(path), str(tmp_path / "out"), quiet=True)
    assert code in (0, 1)  # completed or not: the outputs are written either way
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["min_separation_m"] < d_c  # the case this test needs
    assert summary["separation_below_d_c"] is True
    assert f"below d_c = {d_c:g} m" in capsys.readouterr().err
