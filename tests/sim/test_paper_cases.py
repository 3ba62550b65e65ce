"""The paper's simulation cases 1-4 (section 6.1) reproduced by `simulate` (eq. 10).

Numbers asserted here are the paper's (figures 2-9, DESIGN.md's reference numbers); the
mission files in missions/paper/ state the gamma and r_s we chose. They are the paper's
model's (`paper_model`: u_max only, `simulate --paper-model`); `simulate`'s default flies
fly's safety layer too, whose separation guard holds back vehicles that start within its
stop distance (tests/sim/test_simulate_safety.py).
"""

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from gcs_swarm.app import result_track
from gcs_swarm.coverage.control import bounded_law_max_speed
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.metrics import coverage_fraction, min_separation_m
from gcs_swarm.sim.kinematic import SimulationResult, paper_model, simulate

PAPER = Path(__file__).parents[2] / "missions" / "paper"
G0 = 1.5


@cache
def run(name: str) -> SimulationResult:
    mission = load_mission(PAPER / f"{name}.yaml")
    return simulate(mission, safety=paper_model(mission))


def speeds(result: SimulationResult) -> np.ndarray:
    return np.linalg.norm(result.vel_m_s, axis=2)


def initial_min_separation(result: SimulationResult) -> float:
    p = result.pos_m[0]
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e9
    return float(d.min())


def time_on_plane(result: SimulationResult, x_plane: float, tol_m: float) -> np.ndarray:
    """First time each vehicle is within tol_m of the plane x = x_plane and stays there."""
    off = np.abs(result.pos_m[:, :, 0] - x_plane) > tol_m
    last_off = np.array([np.flatnonzero(off[:, i]).max(initial=-1) for i in range(off.shape[1])])
    return result.t_s[np.minimum(last_off + 1, len(result.t_s) - 1)]


# --- case 2: barrier, bounded law (figures 4-5) ---------------------------------------


def test_case2_speed_is_bounded_by_eq18():
    r = run("case2-barrier-bounded")
    bound = bounded_law_max_speed(r.mission.control.gain_diag)
    assert bound == pytest.approx(2.6, abs=0.01)
    assert speeds(r).max() <= bound + 1e-9


def test_case2_speed_stays_near_the_bound_until_the_barrier_at_about_8s():
    r = run("case2-barrier-bounded")
    bound = bounded_law_max_speed(r.mission.control.gain_diag)
    reach = time_on_plane(r, 20.0, 0.05)
    assert reach.min() >= 6.0 and reach.max() <= 11.0, reach
    early = r.t_s <= 5.0  # every vehicle is still far from the barrier here
    assert speeds(r)[early].min() >= 0.95 * bound


def test_case2_ends_on_the_barrier_at_a_centroidal_voronoi_configuration():
    r = run("case2-barrier-bounded")
    final = r.pos_m[-1]
    assert np.abs(final[:, 0] - 20.0).max() < 0.01
    err = np.linalg.norm(r.centroid_m[-1] - final, axis=1)
    assert err.mean() < 0.01
    inside = (final[:, 1:] >= -1e-9) & (final[:, 1:] <= 10 + 1e-9)
    assert inside.all()


def test_case2_cost_is_non_decreasing_once_on_the_plane():
    r = run("case2-barrier-bounded")
    t_on = time_on_plane(r, 20.0, 1e-3).max()
    h = r.cost[r.t_s >= t_on]
    assert len(h) > 10
    assert np.all(np.diff(h) >= -1e-9 * np.abs(h[:-1]).max())


def test_case2_vehicles_never_collide():
    r = run("case2-barrier-bounded")
    floor = min(0.3, initial_min_separation(r))
    assert min_separation_m(result_track(r)) >= floor - 1e-9


def test_case2_barrier_is_covered_at_the_chosen_sensing_range():
    r = run("case2-barrier-bounded")
    assert coverage_fraction(r.mission, r.motion, result_track(r)) >= 0.99


# --- case 1: barrier, linear law (figures 2-3) ----------------------------------------


def test_case1_linear_law_speed_decays_from_its_peak_and_reaches_the_barrier():
    r = run("case1-barrier-linear")
    s = speeds(r)
    # eq. 16: the largest input is at t = 0 (farthest from the centroid), then decays
    assert s.max() == pytest.approx(s[0].max())
    assert s[-1].max() < 0.01
    final = r.pos_m[-1]
    assert np.abs(final[:, 0] - 20.0).max() < 0.01
    assert np.linalg.norm(r.centroid_m[-1] - final, axis=1).mean() < 0.01
    assert min_separation_m(result_track(r)) >= min(0.3, initial_min_separation(r)) - 1e-9


# --- cases 3-4: sweep (figures 6-9) ----------------------------------------------------


@pytest.mark.parametrize("name", ["case4-sweep-bounded", "case3-sweep-linear"])
def test_sweep_vehicles_move_with_the_plane_at_g0_after_about_10s(name):
    """Figures 7 and 9: from about 10 s on every vehicle follows F(t) at g0 along +x.

    Within F(t) the vehicles keep redistributing towards the centroidal configuration of
    the U-shaped section (K_y = K_z = 0.5 makes that slow), so the in-plane speed is
    checked separately: small, never more than 0.25 m/s after 15 s.
    """
    r = run(name)
    end = r.motion.end_s
    moving = (r.t_s > 1.0) & (r.t_s <= end)
    off = np.abs(r.vel_m_s[:, :, 0] - G0).max(axis=1) > 0.05 * G0
    settled_at = r.t_s[np.flatnonzero(off & moving).max() + 1]
    assert 8.0 <= settled_at <= 11.0, f"vehicles settle onto g0 at {settled_at:.2f} s"
    lateral = np.linalg.norm(r.vel_m_s[:, :, 1:], axis=2)[(r.t_s >= 15.0) & (r.t_s <= end)]
    assert lateral.max() <= 0.25


@pytest.mark.parametrize("name", ["case3-sweep-linear", "case4-sweep-bounded"])
def test_sweep_speeds_fall_to_zero_when_the_plane_stops(name):
    r = run(name)
    stop = r.t_s >= r.motion.end_s
    peak_after_stop = speeds(r)[stop].max(axis=1)
    assert speeds(r)[-1].max() < 0.05 * G0
    assert peak_after_stop[-1] < 0.1 * peak_after_stop[0]
    assert np.abs(r.pos_m[-1, :, 0] - 60.0).max() < 0.05


@pytest.mark.parametrize("name", ["case3-sweep-linear", "case4-sweep-bounded"])
def test_sweep_covers_the_volume(name):
    r = run(name)
    assert coverage_fraction(r.mission, r.motion, result_track(r)) >= 0.99
    assert min_separation_m(result_track(r)) >= min(0.3, initial_min_separation(r)) - 1e-9
