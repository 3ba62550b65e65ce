"""Failsafe state machine after PX4 v1.16 ``commander/failsafe/failsafe.cpp`` (+ FailsafeBase).

Edge-triggered sources (an action is added when the condition becomes true while armed):
GCS link loss (``NAV_DLL_ACT``; ignored while the user mode is Land), geofence breach
(``GF_ACTION``, cannot be deferred), battery low / critical / emergency (``COM_LOW_BAT_ACT``;
only when worse than at arming). Each action has PX4's clear condition: Hold clears when the
condition clears, Return / Land clear on a user mode change or disarm, Terminate never.
Deferrable actions stronger than Hold are preceded, in the air, by ``COM_FAIL_ACT_T`` seconds
of Hold (PX4's "triggering Return in 5 seconds").

The mode fallback is continuous: user mode Offboard without signal -> ``COM_OBL_RC_ACT``.
Position (0, the default) is what real PX4 v1.16 SIH does even without RC or joystick
(measured: POSCTL 1.5 s after the last setpoint as HEARTBEAT shows it, brakes, holds its
horizontal position and sinks slowly with centred sticks). Altitude / Stabilized without manual
control end in Return (Land without home) [source reading, not observed]. It is not deferred
and clears as soon as setpoints resume, so the vehicle goes back to Offboard (the user
intention never changed; measured on PX4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, IntEnum

from sim_bridge.autopilot.battery import BatteryWarning
from sim_bridge.autopilot.modes import NavState
from sim_bridge.autopilot.params import ParamStore


class Action(IntEnum):
    """PX4 FailsafeBase::Action, in increasing severity."""

    NONE = 0
    WARN = 1
    FALLBACK_POSCTL = 2
    FALLBACK_ALTCTL = 3
    FALLBACK_STAB = 4
    HOLD = 5
    RTL = 6
    LAND = 7
    DESCEND = 8
    DISARM = 9
    TERMINATE = 10


class Clear(Enum):
    WHEN_CONDITION_CLEARS = "condition"
    ON_MODE_CHANGE_OR_DISARM = "mode_change"
    NEVER = "never"


ACTION_LABELS = {
    Action.HOLD: "Hold",
    Action.RTL: "Return",
    Action.LAND: "Land",
    Action.DESCEND: "Descend",
    Action.DISARM: "Disarm",
    Action.TERMINATE: "Terminate",
    Action.FALLBACK_POSCTL: "Position",
    Action.FALLBACK_ALTCTL: "Altitude",
    Action.FALLBACK_STAB: "Stabilized",
}

_ACTION_MODE = {
    Action.FALLBACK_POSCTL: NavState.POSCTL,
    Action.HOLD: NavState.AUTO_LOITER,
    Action.RTL: NavState.AUTO_RTL,
    Action.LAND: NavState.AUTO_LAND,
    Action.DESCEND: NavState.DESCEND,
    Action.TERMINATE: NavState.TERMINATION,
}


def _dll_action(value: int) -> tuple[Action, Clear]:
    return {
        1: (Action.HOLD, Clear.WHEN_CONDITION_CLEARS),
        2: (Action.RTL, Clear.ON_MODE_CHANGE_OR_DISARM),
        3: (Action.LAND, Clear.ON_MODE_CHANGE_OR_DISARM),
        5: (Action.TERMINATE, Clear.NEVER),
        6: (Action.DISARM, Clear.WHEN_CONDITION_CLEARS),
    }.get(value, (Action.NONE, Clear.WHEN_CONDITION_CLEARS))


def _gf_action(value: int) -> tuple[Action, Clear]:
    return {
        0: (Action.NONE, Clear.WHEN_CONDITION_CLEARS),
        1: (Action.WARN, Clear.WHEN_CONDITION_CLEARS),
        2: (Action.HOLD, Clear.ON_MODE_CHANGE_OR_DISARM),
        3: (Action.RTL, Clear.ON_MODE_CHANGE_OR_DISARM),
        4: (Action.TERMINATE, Clear.NEVER),
        5: (Action.LAND, Clear.ON_MODE_CHANGE_OR_DISARM),
    }.get(value, (Action.WARN, Clear.WHEN_CONDITION_CLEARS))


def _battery_action(value: int, level: BatteryWarning) -> Action:
    """PX4 fromBatteryWarningActParam: 0 warn, 2 land, 3 return at critical / land at emergency."""
    if level == BatteryWarning.CRITICAL:
        return {2: Action.LAND, 3: Action.RTL, 1: Action.RTL}.get(value, Action.WARN)
    if level == BatteryWarning.EMERGENCY:
        return {2: Action.LAND, 3: Action.LAND, 1: Action.RTL}.get(value, Action.WARN)
    return Action.WARN


def _offboard_loss_action(value: int) -> Action:
    return {
        0: Action.FALLBACK_POSCTL,
        1: Action.FALLBACK_ALTCTL,
        2: Action.FALLBACK_STAB,
        3: Action.RTL,
        4: Action.LAND,
        5: Action.HOLD,
        6: Action.TERMINATE,
        7: Action.DISARM,
    }.get(value, Action.FALLBACK_POSCTL)


_CAUSES = {
    "gcs": "no connection to the ground station",
    "geofence": "geofence violation",
    "battery_low": "low battery",
    "battery_critical": "critical battery",
    "battery_emergency": "battery emergency",
    "offboard": "no offboard signal",
}


@dataclass
class _Active:
    action: Action
    clear: Clear
    deferred_until_s: float


@dataclass(frozen=True)
class Conditions:
    """What the failsafe looks at, evaluated by the commander each tick."""

    armed: bool
    in_air: bool
    user_mode: NavState
    offboard_signal_lost: bool
    gcs_lost: bool
    battery_warning: BatteryWarning
    geofence_breached: bool
    home_valid: bool


class Failsafe:
    """Active failsafe actions and the resulting action; ``notices`` collects STATUSTEXTs."""

    def __init__(self, params: ParamStore) -> None:
        self.params = params
        self._active: dict[str, _Active] = {}
        self._last: dict[str, bool] = {}
        self._battery_at_arming = BatteryWarning.NONE
        self._was_armed = False
        self._fallback = Action.NONE
        self.action = Action.NONE
        self.notices: list[tuple[int, str]] = []  # (MAV_SEVERITY, text)
        # Inputs of the last evaluation and when a deferred action falls due (skip if unchanged).
        self._last_inputs: tuple[Conditions, int] | None = None
        self._next_deadline_s = math.inf

    @property
    def in_failsafe(self) -> bool:
        """PX4 ``vehicle_status.failsafe``: an action stronger than a warning is active."""
        return self.action > Action.WARN

    def nav_state(self, user_mode: NavState) -> NavState:
        """The nav state the selected action implies (the user's mode when there is none)."""
        return _ACTION_MODE.get(self.action, user_mode)

    def on_user_mode_change(self) -> None:
        """User takeover: drop every action that a mode change clears (all but Terminate)."""
        self.on_disarm()

    def on_disarm(self) -> None:
        if self._active:
            self._active = {k: a for k, a in self._active.items() if a.clear == Clear.NEVER}
        self._last_inputs = None

    def _notify(self, cause: str, action: Action, delay_s: float = 0.0) -> None:
        label = ACTION_LABELS.get(action)
        if action == Action.WARN or label is None:
            return
        when = f" in {delay_s:.0f} s" if delay_s > 0.0 else ""
        self.notices.append((2, f"Failsafe: {_CAUSES[cause]}, activating {label}{when}"))

    def _edge(self, key: str, condition: bool, action: Action, clear: Clear, c: Conditions,
              now_s: float, deferrable: bool) -> None:
        last = self._last.get(key, False)
        self._last[key] = condition
        if condition and not last and c.armed and action > Action.WARN:
            delay = self.params["COM_FAIL_ACT_T"] if deferrable and c.in_air else 0.0
            if action <= Action.HOLD:
                delay = 0.0
            self._active[key] = _Active(action, clear, now_s + delay)
            self._notify(key, action, delay)
        elif not condition and last:
            active = self._active.get(key)
            if active is not None and active.clear == Clear.WHEN_CONDITION_CLEARS:
                del self._active[key]

    def update(self, c: Conditions, now_s: float) -> Action:
        """Re-evaluate; returns the selected action (DISARM: the commander must disarm)."""
        p = self.params
        inputs = (c, p.version)
        if inputs == self._last_inputs and now_s < self._next_deadline_s:
            return self.action
        self._last_inputs = inputs
        if c.armed and not self._was_armed:
            self._battery_at_arming = c.battery_warning
        self._was_armed = c.armed
        if not c.armed and self._active:
            self._active = {k: a for k, a in self._active.items() if a.clear == Clear.NEVER}
        dll = int(p["NAV_DLL_ACT"])
        if dll != 0 and c.user_mode not in (NavState.AUTO_LAND, NavState.AUTO_PRECLAND):
            action, clear = _dll_action(dll)
            self._edge("gcs", c.gcs_lost, action, clear, c, now_s, deferrable=True)
        else:
            self._last["gcs"] = c.gcs_lost
        gf_action, gf_clear = _gf_action(int(p["GF_ACTION"]))
        self._edge("geofence", c.geofence_breached, gf_action, gf_clear, c, now_s, deferrable=False)
        bat_param = int(p["COM_LOW_BAT_ACT"]) if c.battery_warning > self._battery_at_arming else 0
        for level, key in (
            (BatteryWarning.LOW, "battery_low"),
            (BatteryWarning.CRITICAL, "battery_critical"),
            (BatteryWarning.EMERGENCY, "battery_emergency"),
        ):
            self._edge(key, c.battery_warning >= level, _battery_action(bat_param, level),
                       Clear.ON_MODE_CHANGE_OR_DISARM, c, now_s, deferrable=True)
        fallback = self._mode_fallback(c)
        if c.armed and fallback > Action.WARN and self._fallback <= Action.WARN:
            self._notify("offboard", fallback)
        self._fallback = fallback if c.armed else Action.NONE
        selected = self._fallback
        self._next_deadline_s = math.inf
        for active in self._active.values():
            if now_s >= active.deferred_until_s:
                action = active.action
            else:
                action = Action.HOLD
                self._next_deadline_s = min(self._next_deadline_s, active.deferred_until_s)
            selected = max(selected, action)
        self.action = selected
        return selected

    def _mode_fallback(self, c: Conditions) -> Action:
        if c.user_mode != NavState.OFFBOARD or not c.offboard_signal_lost:
            return Action.NONE
        action = _offboard_loss_action(int(self.params["COM_OBL_RC_ACT"]))
        if action in (Action.FALLBACK_ALTCTL, Action.FALLBACK_STAB):
            # No manual control in SITL: Altitude/Stabilized cannot run -> Return.
            action = Action.RTL
        if action == Action.RTL and not c.home_valid:
            action = Action.LAND
        return action
