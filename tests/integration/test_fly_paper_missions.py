"""The paper's flown missions with `fly` on the built-in simulator (in lockstep, as fast as
possible: the flight of any speed-up, test_fly_lockstep.py): the section 8.3 crop field in
each setpoint form (velocity, position, attitude; test_fly_setpoint_forms.py adds the tlog rate
checks of each form on a shortened field), and case 5's failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_fly_helpers import footprint_coverage, read_summary

from gcs_swarm.mission.loader import load_mission
from gcs_swarm.task_motion import motion_for

pytestmark = pytest.mark.integration

MISSIONS = Path(__file__).parents[2] / "missions/paper"
D_C = 0.5


def _swarm_velocity(data: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Mean (vx, vy) of all vehicles over task time [t0, t1]."""
    sel = (data[:, 0] >= t0) & (data[:, 0] <= t1)
    return data[sel][:, 5:7].mean(axis=0)


@pytest.mark.parametrize("form", ["velocity", "position", "attitude"])
def test_crop_field_is_covered_with_the_papers_turns(reference_flight, form) -> None:
    # flown once at --speed max (lockstep: the flight of any speed), shared with
    # test_fly_lockstep.py's loaded-machine test
    code, out, mission_path = reference_flight("sitl-crop-field.yaml", form)
    summary = read_summary(out)
    assert code == 0, "\n".join(summary["events"])
    assert summary["setpoint_form"] == form

    # coverage of the field from trajectory.csv: 4 m square footprints, 0.25 m grid
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert footprint_coverage(data[:, 2:4], 32, 40) >= 0.99
    assert summary["coverage_fraction"] >= 0.99

    # the turns: north along the first strip, east at the first corner pair, south, ...
    turns = motion_for(load_mission(mission_path).task).turn_times_s  # 40 50 90 100 140 150
    np.testing.assert_allclose(turns, [40, 50, 90, 100, 140, 150])
    legs = [(5, turns[0]), (turns[1], turns[2]), (turns[3], turns[4]), (turns[5], 185)]
    for k, (a, b) in enumerate(legs):
        vx, vy = _swarm_velocity(data, a + 5, b - 3)
        assert abs(vx) < 0.2 and (vy > 0.8 if k % 2 == 0 else vy < -0.8), (k, vx, vy)
    for a, b in zip(turns[0::2], turns[1::2], strict=True):  # the steps to the next strip
        vx, vy = _swarm_velocity(data, a + 3, b - 1)
        assert vx > 0.5 and abs(vy) < 0.3, (a, vx, vy)
    # each strip's end: the swarm's northward speed changes sign within 3 s of the turn, and
    # is below 0.4 m/s 5-8 s after it. Since the stand-in follows PX4 (its take-off, velocity
    # response and EKF-like estimate error; tests/px4/test_stand_in_calibration.py), the
    # velocity form's swarm, like the attitude form's before, is still catching up with F at
    # up to 0.31 m/s across the strip step
    still = 0.4
    t = np.unique(data[:, 0])
    vy_t = np.array([data[data[:, 0] == ti, 6].mean() for ti in t])
    for corner, sign in ((turns[0], 1), (turns[2], -1), (turns[4], 1)):
        before = (t > corner - 10) & (t < corner - 5)
        after = (t > corner + 5) & (t < corner + 8)
        assert (np.sign(vy_t[before]) == sign).all() and (np.abs(vy_t[after]) < still).all()
        stop_t = t[(t > corner - 10) & (np.abs(vy_t) < still)][0]
        assert abs(stop_t - corner) < 3.0, (corner, stop_t)

    assert summary["min_separation_flight_m"] >= D_C
    assert summary["max_speed_mps"] <= 3.5
    assert np.linalg.norm(data[:, 5:8], axis=1).max() <= 3.5


def test_case5_survivors_repartition_after_each_loss(reference_flight) -> None:
    code, out, _ = reference_flight("case5-failures.yaml", None)
    summary = read_summary(out)
    events = summary["events"]
    assert code == 0, "\n".join(events)
    assert summary["vehicles_lost"] == [2, 5, 7, 9]
    run_start = next(float(e.split()[0]) for e in events if e.endswith("phase run"))
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    for sid, kill_at in ((2, 13.0), (5, 21.0), (7, 26.0), (9, 31.0)):
        drop = next(float(e.split()[0]) - run_start for e in events
                    if f"vehicle {sid} dropped" in e)
        # detected by the heartbeat timeout (3 s) after the kill, and no later than 1 s more
        assert kill_at < drop <= kill_at + 3.0 + 1.0, (sid, drop)
        # out of the partition from the next tick on: no trajectory rows after the drop
        assert data[data[:, 1] == sid, 0].max() <= drop + 1.0 / 20 + 1e-6
    assert summary["min_separation_flight_m"] >= D_C
