"""The same MAVSDK flight (connect, arm, take off, offboard 5 m north and 3 m up, land,
auto-disarm; ``mavsdk_flight.py``) flown against real PX4 SITL and against the stand-in, each in
its own network namespace: both must end the same way."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
from sitl import Netns, sim_bridge_argv, wait_ready_lines

pytestmark = pytest.mark.timeout(400)

#: MAVSDK's acks (0.5 s) and heartbeat timeout (3 s) are wall-clock: a modest speed-up only
STAND_IN_SPEED = 2.0
#: the mode sequence of the flight as MAVSDK reports it (PX4 v1.16 SIH, measured): boots in
#: Hold, Takeoff until MIS_TAKEOFF_ALT, Hold, Offboard, Land, and Hold again after disarming
MODES = ["HOLD", "TAKEOFF", "HOLD", "OFFBOARD", "LAND", "HOLD"]


def _fly(ns: Netns, scale: float) -> dict[str, Any]:
    proc = ns.python("tests/px4/mavsdk_flight.py", "--time-scale", str(scale))
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out)


def _modes(seq: list[str]) -> list[str]:
    """The flight's modes without a Hold between Offboard and Land: ``Offboard.stop()`` asks
    for Hold and LAND follows at once, so whether a HEARTBEAT shows it is a race."""
    out = [m for k, m in enumerate(seq)
           if not (m == "HOLD" and 0 < k < len(seq) - 1
                   and seq[k - 1] == "OFFBOARD" and seq[k + 1] == "LAND")]
    return [m for k, m in enumerate(out) if k == 0 or out[k - 1] != m]


def _check_outcome(r: dict[str, Any]) -> None:
    assert _modes(r["modes"]) == MODES, r["mode_times_s"]
    # MIS_TAKEOFF_ALT 2.5 m; PX4 ends Takeoff at 2.2-2.3 m of EKF altitude (measured) and its
    # altitude estimate wanders by +-0.2 m
    assert 1.9 <= r["takeoff_alt_m"] <= 3.0
    target_n, target_e, _ = r["offboard_target_ned_m"]
    final_n, final_e, _ = r["final_ned_m"]
    # lands straight down where offboard left it; PX4's EKF output wanders 1-1.5 m
    # horizontally (GPS noise through EKF2), measured 0.7-0.8 m off here
    assert math.hypot(final_n - target_n, final_e - target_e) <= 1.5
    assert abs(r["final_rel_alt_m"]) <= 0.3  # on the ground (baro noise ~0.1 m)
    assert r["landed_states"][-1][1] == "ON_GROUND"
    assert r["armed"][-1][1] is False  # disarmed by itself: nobody sent a disarm
    # auto-disarm COM_DISARM_LAND = 2 s after the land detector: PX4 0.6-2.4 s after
    # touchdown; MAVSDK sees the landed state at EXTENDED_SYS_STATE's rate (+-0.5 s)
    assert 0.1 <= r["touchdown_to_disarm_s"] <= 2.9


@pytest.mark.px4
def test_mavsdk_flight_on_px4(px4_sitl, netns) -> None:
    netns.start_px4(px4_sitl, 1)
    _check_outcome(_fly(netns, 1.0))


@pytest.mark.integration
def test_mavsdk_flight_on_stand_in(netns) -> None:
    sim = netns.popen(sim_bridge_argv(1, speed=STAND_IN_SPEED))
    wait_ready_lines(sim, 1)
    _check_outcome(_fly(netns, STAND_IN_SPEED))
