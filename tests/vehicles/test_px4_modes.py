"""PX4 custom_mode decoding and DO_SET_MODE encoding (reference table, PX4 v1.16)."""

from __future__ import annotations

import math

import pytest

from gcs_swarm.vehicles.autopilots import (
    FlightMode,
    ParamSetting,
    PX4Strategy,
    UnsupportedModeError,
)
from gcs_swarm.vehicles.autopilots.px4 import custom_mode_of

# (custom_mode as PX4 reports it, expected mode) — px4-mavlink.md §2 table
PX4_TABLE = [
    (65536, FlightMode.MANUAL),
    (131072, FlightMode.ALTCTL),
    (196608, FlightMode.POSCTL),
    (16973824, FlightMode.POSCTL),  # ORBIT
    (33751040, FlightMode.POSCTL),  # POSITION_SLOW
    (67371008, FlightMode.MISSION),
    (50593792, FlightMode.HOLD),
    (84148224, FlightMode.RTL),
    (33816576, FlightMode.TAKEOFF),
    (100925440, FlightMode.LAND),
    (134479872, FlightMode.FOLLOW_ME),
    (151257088, FlightMode.PRECLAND),
    (168034304, FlightMode.TAKEOFF),  # VTOL_TAKEOFF
    (17039360, FlightMode.READY),
    (184811520, FlightMode.EXTERNAL),
    (327680, FlightMode.ACRO),
    (393216, FlightMode.OFFBOARD),
    (458752, FlightMode.STABILIZED),
    (655360, FlightMode.TERMINATION),
]


@pytest.mark.parametrize(("custom_mode", "mode"), PX4_TABLE)
def test_every_px4_mode_decodes(custom_mode: int, mode: FlightMode) -> None:
    px4 = PX4Strategy()
    assert px4.decode_mode(29, custom_mode) is mode
    assert px4.decode_mode(157, custom_mode) is mode  # armed doesn't change the mode


def test_no_custom_mode_flag_or_unknown_numbers_are_unknown() -> None:
    px4 = PX4Strategy()
    assert px4.decode_mode(0, 393216) is FlightMode.UNKNOWN
    assert px4.decode_mode(1, 99 << 16) is FlightMode.UNKNOWN
    assert px4.decode_mode(1, (4 << 16) | (7 << 24)) is FlightMode.UNKNOWN


@pytest.mark.parametrize(
    ("mode", "main", "sub"),
    [(FlightMode.HOLD, 4, 3), (FlightMode.OFFBOARD, 6, 0), (FlightMode.LAND, 4, 6),
     (FlightMode.RTL, 4, 5), (FlightMode.TAKEOFF, 4, 2)],
)
def test_set_mode_params_round_trip_through_decode(mode: FlightMode, main: int, sub: int) -> None:
    px4 = PX4Strategy()
    cmd = px4.set_mode(mode, armed=True)
    assert cmd.command == 176
    assert cmd.params[:3] == (129.0, float(main), float(sub))
    assert all(math.isnan(p) for p in cmd.params[3:])
    assert px4.set_mode(mode, armed=False).params[0] == 1.0
    assert px4.decode_mode(int(cmd.params[0]), custom_mode_of(mode)) is mode


def test_arm_takeoff_land_commands_and_offboard_loss_params() -> None:
    px4 = PX4Strategy()
    arm = px4.arm(True)
    assert arm.command == 400 and arm.params[0] == 1.0 and math.isnan(arm.params[1])
    assert px4.arm(False).params[0] == 0.0  # never the 21196 force code
    tko = px4.takeoff(alt_amsl_m=500.0, alt_above_home_m=2.0)
    assert tko.command == 22 and tko.params[6] == 500.0
    assert px4.land().command == 21
    assert px4.return_to_launch().params[1:3] == (4.0, 5.0)
    # offboard-loss failsafe: COM_OF_LOSS_T read; COM_OBL_RC_ACT set to 5 = Hold (INT32) when
    # the coordinator asks for a hold on link loss, else only read
    assert px4.preflight_params(hold_on_link_loss=True) == (
        ParamSetting("COM_OF_LOSS_T"), ParamSetting("COM_OBL_RC_ACT", 5, 6))
    assert [(p.name, p.value) for p in px4.preflight_params(hold_on_link_loss=False)] == [
        ("COM_OF_LOSS_T", None), ("COM_OBL_RC_ACT", None)]
    assert px4.setpoint_mode is FlightMode.OFFBOARD
    with pytest.raises(UnsupportedModeError):
        px4.set_mode(FlightMode.GUIDED, armed=True)
