"""Per-autopilot strategies: mode numbers, command parameters, preflight (failsafe)
parameters and hover thrust, chosen from HEARTBEAT.autopilot by `strategy_for`.

Every module of this package is imported here, so a strategy module registers itself
(`register_autopilot`) just by being in the package: adding an autopilot is one new file.
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import AutopilotStrategy, FlightMode, ModeCommand, ParamSetting, UnsupportedModeError
from .px4 import MAV_AUTOPILOT_PX4, PX4Strategy
from .registry import (
    UnknownAutopilot,
    autopilot_name,
    register_autopilot,
    registered_autopilots,
    strategy_for,
)

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

__all__ = [
    "MAV_AUTOPILOT_PX4",
    "AutopilotStrategy",
    "FlightMode",
    "ModeCommand",
    "PX4Strategy",
    "ParamSetting",
    "UnknownAutopilot",
    "UnsupportedModeError",
    "autopilot_name",
    "register_autopilot",
    "registered_autopilots",
    "strategy_for",
]
