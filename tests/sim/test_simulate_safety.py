"""Issue 16: `simulate` flies `fly`'s safety layer (separation guard, geofence, u_max =
vehicles.max_speed) with fly's parameters, and a separation below d_c is flagged in
summary.json and on the terminal."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs_swarm.app import run_simulate
from gcs_swarm.coordinator.loop import ControlLoop
from gcs_swarm.coverage.control import bounded_law_max_speed, control_input
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.files import read_trajectory
from gcs_swarm.sim.kinematic import paper_model, simulate

PAPER = Path(__file__).parents[2] / "missions" / "paper"
CASE1 = PAPER / "case1-barrier-linear.yaml"
CASE2 = PAPER / "case2-barrier-bounded.yaml"


def _case1(tmp_path: Path, max_speed_m_s: float, duration_s: float = 10.0) -> Path:
    text = CASE1.read_text().replace("max_speed: 8.0", f"max_speed: {max_speed_m_s}")
    text = text.replace("duration: 250", f"duration: {duration_s:g}")
    path = tmp_path / "case1.yaml"
    path.write_text(text)
    return path


REPULSIVE = """control:
  law: repulsive
  gains: [3.0, 3.0, 3.0]
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 20
"""


@pytest.mark.parametrize("law", ["linear", "repulsive"])
def test_simulate_never_exceeds_max_speed(tmp_path, law) -> None:
    path = _case1(tmp_path, 3.5)
    if law == "repulsive":  # |K| = 5.2 m/s: eq. 37 alone asks for more than u_max
        text = path.read_text()
        start = text.index("control:\n")
        path.write_text(text[:start] + REPULSIVE + text[text.index("task:", start):])
    mission = load_mission(str(path))
    assert mission.control.law == law
    result = simulate(mission)
    speed = np.linalg.norm(result.vel_m_s, axis=2)
    # the laws alone ask for more (linear, at the start: ~0.3 x 18 m = 5.4 m/s; repulsive: up
    # to |K| = 5.2 m/s far from the barrier): the clamp is tested
    asked = max(float(np.linalg.norm(control_input(
        mission.control, result.centroid_m[k], result.pos_m[k], mission.vehicles.comm_range_m),
        axis=1).max()) for k in range(len(result.t_s)))
    assert asked > 3.5
    assert speed.max() <= 3.5 + 1e-9  # u_max, to float round-off of the row scaling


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


def test_simulate_flies_the_safety_layer_fly_builds_from_the_mission(tmp_path) -> None:
    mission = load_mission(str(_case1(tmp_path, 3.0, 0.5)))
    flown = ControlLoop(mission).safety
    simulated = simulate(mission).safety
    assert simulated is not None
    assert simulated.max_speed_m_s == flown.max_speed_m_s == 3.0
    assert simulated.stop_distance_m == flown.stop_distance_m  # 1.5 d_c
    assert simulated.guard_distance_m == flown.guard_distance_m
    assert simulated.fence_gain_1_s == flown.fence_gain_1_s
    assert type(simulated.fence) is type(flown.fence)
    np.testing.assert_array_equal(simulated.fence.min_m, flown.fence.min_m)
    np.testing.assert_array_equal(simulated.fence.max_m, flown.fence.max_m)


def _closest_approach_below_floor_m(pos_m: np.ndarray, floor_m: np.ndarray) -> float:
    """How far any pair came inside its floor over a run (pos_m (T, N, 3) m), m (<= 0: never)."""
    worst = -np.inf
    for pos in pos_m:
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
        np.fill_diagonal(d, np.inf)
        worst = max(worst, float((floor_m - d).max()))
    return worst


def test_a_300_vehicle_barrier_run_with_the_bounded_law_flags_its_separation(
        tmp_path, capsys) -> None:
    """Paper case 2 (bounded law, K = diag(2.5, 0.5, 0.5)) with 300 vehicles in its 4 x 4 x 2 m
    start box: they start 4 cm apart at the closest (below d_c), and 2 s (40 ticks) of the
    flight towards the barrier is where the unguarded law closes pairs that started apart."""
    text = CASE2.read_text().replace("count: 20", "count: 300")
    path = tmp_path / "case2-300.yaml"
    path.write_text(text.replace("duration: 100", "duration: 2"))
    mission = load_mission(str(path))
    d_c = mission.control.repulsion_distance_m
    out = tmp_path / "out"
    code = run_simulate(str(path), str(out), quiet=True)
    assert code in (0, 1)  # completed or not (2 s do not reach the barrier): outputs written
    summary = json.loads((out / "summary.json").read_text())
    assert summary["vehicles"] == 300 and summary["separation_guard"] is True
    assert summary["separation_below_d_c"] is (summary["min_separation_m"] < d_c)
    assert summary["separation_below_d_c"] is True
    err = capsys.readouterr().err
    assert (f"the closest two vehicles came {summary['min_separation_m']:.3f} m apart, "
            f"below d_c = {d_c:g} m (summary.json: separation_below_d_c)") in err
    assert summary["max_speed_mps"] <= bounded_law_max_speed(mission.control.gain_diag) + 1e-9

    t, veh, pos, _vel = read_trajectory(out / "trajectory.csv")
    ticks = np.unique(t)
    guarded = np.stack([pos[t == tk][np.argsort(veh[t == tk])] for tk in ticks])  # (T, N, 3)
    # the guard's spec, in a kinematic flight (p' = u exactly, no lag): a pair never comes
    # closer than it started, nor inside the stop distance (1.5 d_c) if it started outside
    stop_m = 1.5 * d_c
    start = guarded[0]
    floor_m = np.minimum(np.linalg.norm(start[:, None] - start[None], axis=2), stop_m)
    # trajectory.csv's 5 decimals round each coordinate by <= 5 um: 2e-5 m on a distance
    assert _closest_approach_below_floor_m(guarded, floor_m) <= 2e-5
    # without the guard (the paper's model) the same law closes pairs far inside their floor
    unguarded = simulate(mission, safety=paper_model(mission))
    np.testing.assert_allclose(unguarded.pos_m[0], start, atol=1e-5)  # same start, 5 decimals
    assert _closest_approach_below_floor_m(unguarded.pos_m, floor_m) > 0.1
