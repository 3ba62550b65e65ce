"""The autopilot registry: HEARTBEAT.autopilot picks the strategy; an autopilot without one
gets a fallback that builds no command, and the proxy built on it is never in a setpoint
mode; the PX4 strategy owns hover thrust and yaw policy."""

from __future__ import annotations

import pytest
from vehicle_wire import wire

from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.autopilots import (
    MAV_AUTOPILOT_PX4,
    FlightMode,
    PX4Strategy,
    UnknownAutopilot,
    UnsupportedModeError,
    register_autopilot,
    registered_autopilots,
    strategy_for,
)
from gcs_swarm.vehicles.autopilots.px4 import custom_mode_of
from gcs_swarm.vehicles.fleet import Fleet

MAV_AUTOPILOT_ARDUPILOTMEGA = 3


def test_px4_heartbeat_value_gives_the_px4_strategy() -> None:
    assert MAV_AUTOPILOT_PX4 == 12
    assert isinstance(strategy_for(12), PX4Strategy)
    assert strategy_for(12).supported
    assert registered_autopilots()[12] == "PX4"


@pytest.mark.parametrize("autopilot_id", [MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 8, 200])
def test_autopilot_without_a_strategy_gets_a_fallback_that_refuses(autopilot_id: int) -> None:
    s = strategy_for(autopilot_id)
    assert isinstance(s, UnknownAutopilot) and not s.supported
    # PX4's OFFBOARD number (main 6) must not decode as a setpoint mode of another autopilot
    assert s.decode_mode(1, custom_mode_of(FlightMode.OFFBOARD)) is FlightMode.UNKNOWN
    for build in (lambda: s.arm(True), s.land, s.return_to_launch,
                  lambda: s.set_mode(FlightMode.HOLD, armed=True),
                  lambda: s.takeoff(500.0, 2.0)):
        with pytest.raises(UnsupportedModeError):
            build()
    assert s.preflight_params(hold_on_link_loss=True) == ()


def test_fallback_names_the_autopilot_and_what_is_supported() -> None:
    assert strategy_for(MAV_AUTOPILOT_ARDUPILOTMEGA).name == (
        "MAV_AUTOPILOT_ARDUPILOTMEGA (no strategy; supported: PX4)")
    assert strategy_for(200).name.startswith("MAV_AUTOPILOT 200 ")


def test_fleet_builds_each_vehicle_on_its_heartbeat_autopilot() -> None:
    fleet = Fleet(245, 190, Origin(47.0, 8.0, 400.0))
    offboard = custom_mode_of(FlightMode.OFFBOARD)
    for sys_id, autopilot in ((1, MAV_AUTOPILOT_PX4), (2, MAV_AUTOPILOT_ARDUPILOTMEGA)):
        hb = mavlink2.MAVLink_heartbeat_message(2, autopilot, 1 | 128, offboard, 4, 3)
        fleet.handle(wire(hb, sys_id), 0.0)
    px4, other = fleet.vehicles[1], fleet.vehicles[2]
    assert px4.strategy.name == "PX4" and px4.in_setpoint_mode
    assert not other.strategy.supported and not other.in_setpoint_mode


def test_a_value_registers_once() -> None:
    with pytest.raises(ValueError, match="MAV_AUTOPILOT_PX4 already has a strategy"):
        register_autopilot(MAV_AUTOPILOT_PX4)(PX4Strategy)


def test_px4_hover_thrust() -> None:
    px4 = PX4Strategy()
    assert px4.hover_thrust_param == "MPC_THR_HOVER"
    # MPC_THR_HOVER's range is 0.1..0.8 (PX4 mc_pos_control_params.c)
    assert px4.hover_thrust_norm(0.592) == pytest.approx(0.592)
    assert px4.hover_thrust_norm(1.0) is None and px4.hover_thrust_norm(0.05) is None
    assert px4.params_bytewise
