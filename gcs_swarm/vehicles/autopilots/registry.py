"""MAV_AUTOPILOT (HEARTBEAT.autopilot) -> autopilot strategy, with a fallback that refuses.

skybrush-server's idea (``flockwave/server/ext/mavlink/autopilots.py``): each strategy class
registers itself for the MAV_AUTOPILOT value it speaks; a vehicle whose autopilot has no
strategy gets `UnknownAutopilot`, which decodes no mode and builds no command, so the
lifecycle refuses it at preflight with a message that names the autopilot, instead of
commanding it with another autopilot's numbers (ArduPilot's custom mode 6 is RTL, PX4's is
OFFBOARD).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from gcs_swarm.mavlink.dialect import mavlink2

from .base import AutopilotStrategy, FlightMode, ModeCommand, ParamSetting, UnsupportedModeError

_T = TypeVar("_T")
_REGISTRY: dict[int, Callable[[], AutopilotStrategy]] = {}


def autopilot_name(autopilot_id: int) -> str:
    """MAVLink's name of a MAV_AUTOPILOT value ("MAV_AUTOPILOT_PX4"), or the number."""
    entry = mavlink2.enums["MAV_AUTOPILOT"].get(autopilot_id)
    return f"MAV_AUTOPILOT {autopilot_id}" if entry is None else entry.name


def register_autopilot(autopilot_id: int) -> Callable[[_T], _T]:
    """Class decorator: the class (constructed without arguments) is the strategy for
    HEARTBEAT.autopilot == ``autopilot_id``. Registering a value twice is an error."""

    def register(cls: _T) -> _T:
        if autopilot_id in _REGISTRY:
            raise ValueError(f"{autopilot_name(autopilot_id)} already has a strategy: "
                             f"{_REGISTRY[autopilot_id]!r}")
        _REGISTRY[autopilot_id] = cls  # type: ignore[assignment]
        return cls

    return register


def registered_autopilots() -> dict[int, str]:
    """MAV_AUTOPILOT value -> strategy name, of every registered strategy."""
    return {k: make().name for k, make in sorted(_REGISTRY.items())}


def strategy_for(autopilot_id: int) -> AutopilotStrategy:
    """A new strategy for a HEARTBEAT ``autopilot`` value; `UnknownAutopilot` if none is
    registered for it."""
    make = _REGISTRY.get(autopilot_id)
    return UnknownAutopilot(autopilot_id) if make is None else make()


class UnknownAutopilot:
    """The fallback for an autopilot without a strategy: every mode decodes as UNKNOWN (so the
    vehicle is never in its setpoint mode) and every command raises UnsupportedModeError."""

    supported = False
    setpoint_mode = FlightMode.OFFBOARD  # never decoded: in_setpoint_mode stays False
    unset_param = 0.0
    params_bytewise = True
    hover_thrust_param: str | None = None

    def __init__(self, autopilot_id: int) -> None:
        self.autopilot_id = autopilot_id
        known = ", ".join(registered_autopilots().values()) or "none"
        self.name = f"{autopilot_name(autopilot_id)} (no strategy; supported: {known})"

    def preflight_params(self, *, hold_on_link_loss: bool) -> tuple[ParamSetting, ...]:
        return ()

    def hover_thrust_norm(self, value: float) -> float | None:
        return None

    def decode_mode(self, base_mode: int, custom_mode: int) -> FlightMode:
        return FlightMode.UNKNOWN

    def _refuse(self) -> ModeCommand:
        raise UnsupportedModeError(f"no commands for {self.name}")

    def set_mode(self, mode: FlightMode, *, armed: bool) -> ModeCommand:
        return self._refuse()

    def arm(self, arm: bool) -> ModeCommand:
        return self._refuse()

    def takeoff(self, alt_amsl_m: float, alt_above_home_m: float) -> ModeCommand:
        return self._refuse()

    def land(self) -> ModeCommand:
        return self._refuse()

    def return_to_launch(self) -> ModeCommand:
        return self._refuse()
