"""Per-autopilot strategies: mode numbers, command parameters, offboard-loss parameters."""

from __future__ import annotations

from .base import AutopilotStrategy, FlightMode, ModeCommand, UnsupportedModeError
from .px4 import PX4Strategy

MAV_AUTOPILOT_PX4 = 12


def strategy_for(autopilot_id: int) -> AutopilotStrategy:
    """The strategy for a HEARTBEAT ``autopilot`` field.

    Like MAVSDK, anything that is not a known other autopilot uses the PX4 encoding.
    """
    return PX4Strategy()


__all__ = [
    "MAV_AUTOPILOT_PX4",
    "AutopilotStrategy",
    "FlightMode",
    "ModeCommand",
    "PX4Strategy",
    "UnsupportedModeError",
    "strategy_for",
]
