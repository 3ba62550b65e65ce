"""PX4's MAVLink numbers: custom_mode main/sub modes and command parameters (PX4 v1.16).

custom_mode = (sub_mode << 24) | (main_mode << 16) (PX4 ``px4_custom_mode.h``); DO_SET_MODE
takes base_mode (CUSTOM_MODE_ENABLED = 1) in param1, main in param2, sub in param3. Unset
command parameters are NaN, as MAVSDK sends them to PX4.
"""

from __future__ import annotations

import math

from .base import (
    MAV_PARAM_TYPE_INT32,
    FlightMode,
    ModeCommand,
    ParamSetting,
    UnsupportedModeError,
)
from .registry import register_autopilot

MAV_AUTOPILOT_PX4 = 12

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO = 1, 2, 3, 4
MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED, MAIN_RATTITUDE, MAIN_TERMINATION = 5, 6, 7, 8, 10

AUTO_READY, AUTO_TAKEOFF, AUTO_LOITER, AUTO_MISSION, AUTO_RTL, AUTO_LAND = 1, 2, 3, 4, 5, 6
AUTO_FOLLOW_TARGET, AUTO_PRECLAND, AUTO_VTOL_TAKEOFF = 8, 9, 10
AUTO_EXTERNAL_FIRST, AUTO_EXTERNAL_LAST = 11, 18

_MAIN_MODES: dict[int, FlightMode] = {
    MAIN_MANUAL: FlightMode.MANUAL,
    MAIN_ALTCTL: FlightMode.ALTCTL,
    MAIN_POSCTL: FlightMode.POSCTL,  # sub 1 ORBIT, 2 POSITION_SLOW: still POSCTL (MAVSDK)
    MAIN_ACRO: FlightMode.ACRO,
    MAIN_OFFBOARD: FlightMode.OFFBOARD,
    MAIN_STABILIZED: FlightMode.STABILIZED,
    MAIN_RATTITUDE: FlightMode.STABILIZED,
    MAIN_TERMINATION: FlightMode.TERMINATION,
}

_AUTO_SUBMODES: dict[int, FlightMode] = {
    AUTO_READY: FlightMode.READY,
    AUTO_TAKEOFF: FlightMode.TAKEOFF,
    AUTO_LOITER: FlightMode.HOLD,
    AUTO_MISSION: FlightMode.MISSION,
    AUTO_RTL: FlightMode.RTL,
    AUTO_LAND: FlightMode.LAND,
    AUTO_FOLLOW_TARGET: FlightMode.FOLLOW_ME,
    AUTO_PRECLAND: FlightMode.PRECLAND,
    AUTO_VTOL_TAKEOFF: FlightMode.TAKEOFF,
}

#: mode -> (main, sub) that DO_SET_MODE accepts for it
_MODE_NUMBERS: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (MAIN_MANUAL, 0),
    FlightMode.ALTCTL: (MAIN_ALTCTL, 0),
    FlightMode.POSCTL: (MAIN_POSCTL, 0),
    FlightMode.ACRO: (MAIN_ACRO, 0),
    FlightMode.OFFBOARD: (MAIN_OFFBOARD, 0),
    FlightMode.STABILIZED: (MAIN_STABILIZED, 0),
    FlightMode.TAKEOFF: (MAIN_AUTO, AUTO_TAKEOFF),
    FlightMode.HOLD: (MAIN_AUTO, AUTO_LOITER),
    FlightMode.MISSION: (MAIN_AUTO, AUTO_MISSION),
    FlightMode.RTL: (MAIN_AUTO, AUTO_RTL),
    FlightMode.LAND: (MAIN_AUTO, AUTO_LAND),
    FlightMode.FOLLOW_ME: (MAIN_AUTO, AUTO_FOLLOW_TARGET),
    FlightMode.PRECLAND: (MAIN_AUTO, AUTO_PRECLAND),
}

_NAN = math.nan
#: COM_OBL_RC_ACT = 5: offboard lost -> Hold (PX4's default falls back to RTL without RC, which
#: climbs and flies home; Hold leaves a vehicle whose coordinator died where it is)
OBL_ACT_HOLD = 5
#: MPC_THR_HOVER's range (PX4 mc_pos_control_params.c: @min 0.1, @max 0.8; default 0.5)
HOVER_THRUST_RANGE = (0.1, 0.8)


def encode_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4 custom_mode for a main/sub mode pair."""
    return (sub_mode << 24) | (main_mode << 16)


def split_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def custom_mode_of(mode: FlightMode) -> int:
    """The custom_mode PX4 reports in HEARTBEAT while in ``mode`` (UnsupportedModeError if
    PX4 has no such mode)."""
    try:
        return encode_custom_mode(*_MODE_NUMBERS[mode])
    except KeyError:
        raise UnsupportedModeError(f"PX4 has no {mode.value} mode") from None


@register_autopilot(MAV_AUTOPILOT_PX4)
class PX4Strategy:
    """PX4 v1.16 (multicopter): OFFBOARD follows setpoints; COM_OF_LOSS_T/COM_OBL_RC_ACT
    govern what happens when they stop; MPC_THR_HOVER is the hover thrust; every vehicle
    holds heading east (mission ENU yaw 0) in attitude setpoints, and velocity/position
    setpoints leave yaw unset (PX4 keeps its heading)."""

    name = "PX4"
    supported = True
    setpoint_mode = FlightMode.OFFBOARD
    unset_param = _NAN
    params_bytewise = True
    hover_thrust_param = "MPC_THR_HOVER"

    def preflight_params(self, *, hold_on_link_loss: bool) -> tuple[ParamSetting, ...]:
        # COM_OF_LOSS_T: how long without setpoints before the failsafe (read, reported)
        act = ParamSetting("COM_OBL_RC_ACT", OBL_ACT_HOLD if hold_on_link_loss else None,
                           MAV_PARAM_TYPE_INT32)
        return (ParamSetting("COM_OF_LOSS_T"), act)

    def hover_thrust_norm(self, value: float) -> float | None:
        lo, hi = HOVER_THRUST_RANGE
        return float(value) if lo <= value <= hi else None

    def decode_mode(self, base_mode: int, custom_mode: int) -> FlightMode:
        if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return FlightMode.UNKNOWN  # MAVSDK: flight mode only with the custom-mode bit
        main, sub = split_custom_mode(custom_mode)
        if main == MAIN_AUTO:
            if AUTO_EXTERNAL_FIRST <= sub <= AUTO_EXTERNAL_LAST:
                return FlightMode.EXTERNAL
            return _AUTO_SUBMODES.get(sub, FlightMode.UNKNOWN)
        return _MAIN_MODES.get(main, FlightMode.UNKNOWN)

    def set_mode(self, mode: FlightMode, *, armed: bool) -> ModeCommand:
        try:
            main, sub = _MODE_NUMBERS[mode]
        except KeyError:
            raise UnsupportedModeError(f"PX4 cannot be commanded into {mode.value}") from None
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        params = (float(base), float(main), float(sub), _NAN, _NAN, _NAN, _NAN)
        return ModeCommand(MAV_CMD_DO_SET_MODE, params)

    def arm(self, arm: bool) -> ModeCommand:
        return ModeCommand(MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,) + (_NAN,) * 6)

    def takeoff(self, alt_amsl_m: float, alt_above_home_m: float) -> ModeCommand:
        # PX4 reads param7 as altitude AMSL (NaN -> MIS_TAKEOFF_ALT above home)
        return ModeCommand(MAV_CMD_NAV_TAKEOFF, (_NAN,) * 6 + (float(alt_amsl_m),))

    def land(self) -> ModeCommand:
        return ModeCommand(MAV_CMD_NAV_LAND, (_NAN,) * 7)

    def return_to_launch(self) -> ModeCommand:
        # MAVSDK's return_to_launch() uses DO_SET_MODE(AUTO, RTL) rather than NAV_RTL
        return self.set_mode(FlightMode.RTL, armed=True)
