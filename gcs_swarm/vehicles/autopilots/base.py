"""The autopilot strategy interface: everything that differs between PX4 and ArduPilot.

The coordinator speaks only in `FlightMode` values and asks the vehicle's strategy for the
numbers: HEARTBEAT custom_mode decoding, DO_SET_MODE parameters, which mode follows external
setpoints, the parameters read and written before arming (the setpoint-loss failsafe) and the
parameter that holds the hover thrust (the attitude form's thrust normalisation). The heading
is not the autopilot's: every setpoint commands the mission's (`ControlLoop.yaw_enu_rad`).

A strategy is chosen from HEARTBEAT.autopilot (MAV_AUTOPILOT) through the registry in
`autopilots.registry`. Adding ArduPilot means adding one file, `autopilots/ardupilot.py`, with
a class that implements this Protocol (GUIDED as its setpoint mode, its own custom_mode
numbers, 0 instead of NaN for unset command parameters, parameters as plain floats,
FS_GCS_ENABLE / WP_YAW_BEHAVIOR as preflight parameters, MOT_THST_HOVER as hover thrust),
decorated with ``@register_autopilot(MAV_AUTOPILOT_ARDUPILOTMEGA)``; the package imports every
module in it. The lifecycle's command order is PX4's (arm in the current mode, NAV_TAKEOFF,
stream, switch to the setpoint mode); ArduPilot takes NAV_TAKEOFF only in GUIDED, so it will
also need a mode to switch to before arming, which this Protocol does not have yet.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


class FlightMode(enum.Enum):
    """Autopilot-neutral flight modes (MAVSDK's FlightMode plus GUIDED for ArduPilot)."""

    UNKNOWN = "unknown"
    READY = "ready"
    TAKEOFF = "takeoff"
    HOLD = "hold"
    MISSION = "mission"
    RTL = "rtl"
    LAND = "land"
    OFFBOARD = "offboard"
    GUIDED = "guided"
    FOLLOW_ME = "follow_me"
    PRECLAND = "precland"
    MANUAL = "manual"
    ALTCTL = "altctl"
    POSCTL = "posctl"
    ACRO = "acro"
    STABILIZED = "stabilized"
    TERMINATION = "termination"
    EXTERNAL = "external"


class UnsupportedModeError(ValueError):
    """The autopilot has no way to be commanded into this mode."""


@dataclass(frozen=True)
class ModeCommand:
    """A MAVLink command as id and its seven float parameters (NaN = unset for PX4)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True)
class ParamSetting:
    """A parameter the coordinator reads before arming, and sets first when ``value`` is
    given (``param_type``: MAV_PARAM_TYPE of the value, e.g. 6 INT32, 9 REAL32)."""

    name: str
    value: float | None = None
    param_type: int = MAV_PARAM_TYPE_REAL32


class AutopilotStrategy(Protocol):
    """What the coordinator needs to know about one autopilot family."""

    @property
    def name(self) -> str:
        """Human-readable family name ("PX4")."""
        ...

    @property
    def supported(self) -> bool:
        """The coordinator can fly this autopilot (False only for the unknown-autopilot
        fallback, which the lifecycle refuses at preflight)."""
        ...

    @property
    def setpoint_mode(self) -> FlightMode:
        """The mode in which the vehicle follows streamed setpoints (PX4 OFFBOARD, ArduPilot
        GUIDED)."""
        ...

    @property
    def unset_param(self) -> float:
        """What an unused command parameter is sent as (PX4 NaN, ArduPilot 0)."""
        ...

    @property
    def params_bytewise(self) -> bool:
        """Integer parameters travel byte-wise in PARAM_VALUE's float (PX4), else as a plain
        float (ArduPilot)."""
        ...

    @property
    def hover_thrust_param(self) -> str | None:
        """The parameter that holds the collective thrust (0..1) the vehicle hovers at (PX4
        MPC_THR_HOVER), None if the autopilot has none."""
        ...

    def preflight_params(self, *, hold_on_link_loss: bool) -> tuple[ParamSetting, ...]:
        """The parameters read (and set) before arming: those that govern the vehicle's own
        setpoint-loss failsafe. ``hold_on_link_loss``: set them so that a vehicle whose
        setpoints stop (the coordinator died) holds where it is; else only read them."""
        ...

    def hover_thrust_norm(self, value: float) -> float | None:
        """The hover thrust fraction (0..1) a read of `hover_thrust_param` gave, None if the
        value is outside the range the autopilot allows (then the default model is used)."""
        ...

    def decode_mode(self, base_mode: int, custom_mode: int) -> FlightMode:
        """The flight mode a HEARTBEAT reports."""
        ...

    def set_mode(self, mode: FlightMode, *, armed: bool) -> ModeCommand:
        """The command that switches to ``mode``; UnsupportedModeError if there is none."""
        ...

    def arm(self, arm: bool) -> ModeCommand:
        """COMPONENT_ARM_DISARM (never forced)."""
        ...

    def takeoff(self, alt_amsl_m: float, alt_above_home_m: float) -> ModeCommand:
        """NAV_TAKEOFF to the given altitude (each autopilot reads one of the two)."""
        ...

    def land(self) -> ModeCommand:
        """Land at the current position."""
        ...

    def return_to_launch(self) -> ModeCommand:
        """Return to launch (home) and land."""
        ...
