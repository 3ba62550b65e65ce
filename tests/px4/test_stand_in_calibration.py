"""The stand-in reproduces real PX4 v1.16 SIH by default: each row of the calibration table
flown with the same scripted sequence (sequences.calibration_flight) as on PX4, asserted
against PX4's measured figure with a stated tolerance. PX4's figures were measured with
../shared/px4-sitl on this project's 2-core machines (benchmarks/fidelity.py prints both).

No sockets and no wall clock: the stand-in world is stepped explicitly, so each run is
deterministic for its seed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from sequences import Pilot, WorldLink, calibration_flight

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def runs() -> list[dict[str, Any]]:
    return [calibration_flight(Pilot(WorldLink(seed=seed))) for seed in SEEDS]


def _each(runs: list[dict[str, Any]], key: str) -> list[Any]:
    return [r[key] for r in runs]


def test_spawns_facing_north(runs) -> None:
    # PX4: 0.3 deg and -0.4 deg (359.6) at rest; EKF heading noise well under 5 deg
    for heading in _each(runs, "spawn_heading_deg"):
        assert min(heading, 360.0 - heading) <= 5.0


def test_offboard_accepted_while_disarmed_without_setpoint_stream(runs) -> None:
    # PX4: DO_SET_MODE OFFBOARD on the ground, disarmed, no setpoints -> ACCEPTED (0), and
    # HEARTBEAT shows OFFBOARD; arming in it needs the stream (tests/sim_bridge/autopilot)
    for r in runs:
        assert r["offboard_disarmed_no_stream_result"] == 0
        assert r["offboard_disarmed_mode"] == "OFFBOARD"
        assert r["arm_result"] == 0


def test_takeoff_in_offboard_climbs_like_px4(runs) -> None:
    # PX4: arm ACK -> 2.7 m (position setpoint 3 m up) 5.7 and 6.1 s here, 5.4-5.8 s in the
    # reference (COM_SPOOLUP_TIME 1 s, then the MPC_TKO_RAMP_T 3 s ramp from -g/MPC_Z_VEL_P_ACC
    # to MPC_TKO_SPEED); the issue's tolerance, 25 % of PX4's 5.6 s
    for t in _each(runs, "takeoff_to_2p7_s"):
        assert abs(t - 5.6) <= 0.25 * 5.6
    # peak climb rate: PX4 1.54-1.76 m/s (MPC_TKO_SPEED 1.5 m/s), within 0.3 m/s of that
    for v in _each(runs, "takeoff_max_climb_mps"):
        assert 1.54 - 0.3 <= v <= 1.76 + 0.3


def test_offboard_loss_falls_back_to_position_control_brakes_and_sinks(runs) -> None:
    for r in runs:
        # PX4: OFFBOARD left 1.4-1.8 s after the last setpoint as its 1 Hz HEARTBEAT shows it
        # (1.3-1.6 s in the reference; COM_OF_LOSS_T 1 s); within 0.3 s of that
        assert 1.3 - 0.3 <= r["loss_leave_offboard_s"] <= 1.8 + 0.3
        assert r["loss_mode"] == "POSCTL"  # PX4: COM_OBL_RC_ACT 0 (Position), no RC needed
        # PX4 at 1 m/s: 1.6-2.6 m from the last setpoint to the stop (about 1.1 s still at
        # the last velocity, then braking); "brakes within ~2.7 m" in the reference
        assert 1.6 - 0.3 <= r["loss_drift_m"] <= 2.7
        assert r["loss_climb_m"] <= 0.3  # PX4 <= 0.1 m: no Return climb
        # PX4: sinks 0.67-0.69 m/s with centred sticks (no manual control); +-0.15 m/s
        assert abs(r["loss_sink_mps"] - 0.67) <= 0.15
        # setpoints again: back in OFFBOARD (PX4 0.07-0.12 s; a 1 Hz HEARTBEAT shows it
        # within its period)
        assert r["resume_back_to_offboard_s"] is not None
        assert r["resume_back_to_offboard_s"] <= 1.1


def test_land_detection_and_auto_disarm_follow_touchdown(runs) -> None:
    for r in runs:
        # PX4: landed (EXTENDED_SYS_STATE) -> disarmed 2.0-2.4 s: COM_DISARM_LAND 2 s after
        # the land detector, as seen at PX4's HEARTBEAT rate (1 Hz); within 0.6 s
        assert 2.0 - 0.6 <= r["landed_state_to_disarm_s"] <= 2.4 + 0.6
        # reference: PX4 disarms 0.6-2.4 s after touchdown (the stand-in knows its contact);
        # HEARTBEAT (1 Hz) shows the disarm up to 1 s later
        assert 0.6 <= r["contact_to_disarm_s"] <= 2.4 + 1.0


def test_position_estimate_is_noisy_like_px4_ekf(runs) -> None:
    for r in runs:
        # PX4 hovering: altitude rms 0.06 m, within +-0.2 m (reference); 0.09-0.17 m rms,
        # +-0.22-0.29 m in 15 s at 8 m here (load 9): rms 0.04-0.2 m, excursion 0.1-0.45 m
        assert 0.04 <= r["hover_alt_rms_m"] <= 0.2
        assert 0.1 <= r["hover_alt_dev_max_m"] <= 0.45
        # PX4: 0.26-0.58 m horizontal excursion in 15 s of position hold (the vehicle holds
        # its estimate, so the slow error moves the body, not the telemetry): 0.1-1.0 m
        assert 0.1 <= r["hover_horiz_dev_max_m"] <= 1.0


def test_relative_altitude_differs_from_local_altitude(runs) -> None:
    # PX4: GLOBAL_POSITION_INT.relative_alt - (-LOCAL_POSITION_NED.z) = -0.28, -0.18, -0.16 m
    # here, +0.31 m in the reference: home is the estimate at arming, whose altitude error is a
    # few tenths of a metre. The stand-in's rms over its runs: within 0.05-0.6 m
    diffs = np.array([r["hover_rel_alt_m"] - r["hover_minus_z_m"] for r in runs])
    rms = math.sqrt(float((diffs**2).mean()))
    assert 0.05 <= rms <= 0.6


def test_noise_is_seeded() -> None:
    def track(seed: int) -> list[tuple[float, ...]]:
        pilot = Pilot(WorldLink(seed=seed))
        pilot.run_until(lambda: len(pilot.log.lpn) >= 200, 60.0, "no positions")
        return pilot.log.lpn[:200]

    assert track(5) == track(5)
    assert track(5) != track(6)
