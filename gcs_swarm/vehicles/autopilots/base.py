"""The autopilot strategy interface: everything that differs between PX4 and ArduPilot.

The coordinator speaks only in `FlightMode` values and asks the vehicle's strategy for the
numbers (HEARTBEAT custom_mode decoding, DO_SET_MODE parameters, which mode follows external
setpoints, which parameters govern the offboard-loss failsafe). Adding ArduPilot means adding
an `autopilots/ardupilot.py` implementing this Protocol (GUIDED as its setpoint mode, its own
custom_mode numbers, 0 instead of NaN for unset command parameters) and returning it from
`strategy_for`; nothing in the coordinator changes.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol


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


class AutopilotStrategy(Protocol):
    """What the coordinator needs to know about one autopilot family."""

    @property
    def name(self) -> str:
        """Human-readable family name ("PX4")."""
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
    def offboard_loss_params(self) -> tuple[str, ...]:
        """Parameter names that define the vehicle's own setpoint-loss failsafe."""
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
