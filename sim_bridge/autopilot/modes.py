"""PX4 navigation states, their HEARTBEAT encoding, and DO_SET_MODE decoding (PX4 v1.16).

Sources: ``px4_custom_mode.h`` (custom_mode = sub << 24 | main << 16), ``control_mode.cpp``
(base_mode flags per state), ``Commander::handle_command`` (DO_SET_MODE decoding).
"""

from __future__ import annotations

import math
from enum import IntEnum


class NavState(IntEnum):
    """PX4 ``vehicle_status.nav_state`` values the stand-in knows."""

    MANUAL = 0
    ALTCTL = 1
    POSCTL = 2
    AUTO_MISSION = 3
    AUTO_LOITER = 4
    AUTO_RTL = 5
    POSITION_SLOW = 6
    ACRO = 10
    DESCEND = 12
    TERMINATION = 13
    OFFBOARD = 14
    STAB = 15
    AUTO_TAKEOFF = 17
    AUTO_LAND = 18
    AUTO_FOLLOW_TARGET = 19
    AUTO_PRECLAND = 20
    ORBIT = 21


#: (main, sub) custom mode per nav state (PX4 get_px4_custom_mode).
_MAIN_SUB: dict[NavState, tuple[int, int]] = {
    NavState.MANUAL: (1, 0),
    NavState.ALTCTL: (2, 0),
    NavState.POSCTL: (3, 0),
    NavState.ORBIT: (3, 1),
    NavState.POSITION_SLOW: (3, 2),
    NavState.AUTO_MISSION: (4, 4),
    NavState.AUTO_LOITER: (4, 3),
    NavState.AUTO_RTL: (4, 5),
    NavState.AUTO_TAKEOFF: (4, 2),
    NavState.AUTO_LAND: (4, 6),
    NavState.DESCEND: (4, 6),
    NavState.AUTO_FOLLOW_TARGET: (4, 8),
    NavState.AUTO_PRECLAND: (4, 9),
    NavState.ACRO: (5, 0),
    NavState.OFFBOARD: (6, 0),
    NavState.STAB: (7, 0),
    NavState.TERMINATION: (10, 0),
}

_CUSTOM = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_STABILIZE = 16
_GUIDED = 8
_AUTO = 4
_MANUAL_INPUT = 64
SAFETY_ARMED = 128

_BASE_MODE: dict[NavState, int] = {}
for _s in NavState:
    if _s in (NavState.MANUAL, NavState.ALTCTL, NavState.POSCTL, NavState.POSITION_SLOW,
              NavState.STAB, NavState.ORBIT):
        _BASE_MODE[_s] = _CUSTOM | _MANUAL_INPUT | _STABILIZE
    elif _s == NavState.ACRO:
        _BASE_MODE[_s] = _CUSTOM | _MANUAL_INPUT
    elif _s == NavState.OFFBOARD:
        _BASE_MODE[_s] = _CUSTOM | _STABILIZE
    elif _s == NavState.TERMINATION:
        _BASE_MODE[_s] = _CUSTOM
    else:  # AUTO.* and DESCEND
        _BASE_MODE[_s] = _CUSTOM | _AUTO | _GUIDED | _STABILIZE

#: Human-readable PX4 labels (as in PX4's STATUSTEXTs and QGC).
MODE_LABELS: dict[NavState, str] = {
    NavState.MANUAL: "Manual",
    NavState.ALTCTL: "Altitude",
    NavState.POSCTL: "Position",
    NavState.POSITION_SLOW: "Position Slow",
    NavState.AUTO_MISSION: "Mission",
    NavState.AUTO_LOITER: "Hold",
    NavState.AUTO_RTL: "Return",
    NavState.ACRO: "Acro",
    NavState.DESCEND: "Descend",
    NavState.TERMINATION: "Termination",
    NavState.OFFBOARD: "Offboard",
    NavState.STAB: "Stabilized",
    NavState.AUTO_TAKEOFF: "Takeoff",
    NavState.AUTO_LAND: "Land",
    NavState.AUTO_FOLLOW_TARGET: "Follow Target",
    NavState.AUTO_PRECLAND: "Precision Land",
    NavState.ORBIT: "Orbit",
}

#: pymavlink/MAVProxy-style names (``mavutil.interpret_px4_mode``), for logs and ready lines.
MODE_NAMES: dict[NavState, str] = {
    NavState.MANUAL: "MANUAL",
    NavState.ALTCTL: "ALTCTL",
    NavState.POSCTL: "POSCTL",
    NavState.POSITION_SLOW: "POSCTL",
    NavState.AUTO_MISSION: "MISSION",
    NavState.AUTO_LOITER: "LOITER",
    NavState.AUTO_RTL: "RTL",
    NavState.ACRO: "ACRO",
    NavState.DESCEND: "LAND",
    NavState.TERMINATION: "TERMINATION",
    NavState.OFFBOARD: "OFFBOARD",
    NavState.STAB: "STABILIZED",
    NavState.AUTO_TAKEOFF: "TAKEOFF",
    NavState.AUTO_LAND: "LAND",
    NavState.AUTO_FOLLOW_TARGET: "FOLLOWME",
    NavState.AUTO_PRECLAND: "PRECLAND",
    NavState.ORBIT: "POSCTL",
}

#: Modes that need manual control input (sticks / MANUAL_CONTROL) to run.
NEEDS_MANUAL_CONTROL = frozenset(
    {NavState.MANUAL, NavState.ALTCTL, NavState.POSCTL, NavState.POSITION_SLOW, NavState.STAB,
     NavState.ACRO}
)
#: PX4 ``mode_req_prevent_arming``.
PREVENTS_ARMING = frozenset(
    {NavState.AUTO_RTL, NavState.AUTO_LAND, NavState.DESCEND, NavState.TERMINATION,
     NavState.AUTO_FOLLOW_TARGET, NavState.AUTO_PRECLAND, NavState.ORBIT}
)


def custom_mode(state: NavState) -> int:
    """HEARTBEAT.custom_mode for a nav state."""
    main, sub = _MAIN_SUB[state]
    return (sub << 24) | (main << 16)


def base_mode(state: NavState, armed: bool) -> int:
    """HEARTBEAT.base_mode for a nav state (29/157 auto, 17/145 offboard, ...)."""
    return _BASE_MODE[state] | (SAFETY_ARMED if armed else 0)


class UnsupportedAutoModeError(ValueError):
    """DO_SET_MODE asked for an AUTO sub mode PX4 does not have (e.g. READY)."""


_AUTO_SUBS: dict[int, NavState] = {
    3: NavState.AUTO_LOITER,
    4: NavState.AUTO_MISSION,
    5: NavState.AUTO_RTL,
    2: NavState.AUTO_TAKEOFF,
    6: NavState.AUTO_LAND,
    8: NavState.AUTO_FOLLOW_TARGET,
    9: NavState.AUTO_PRECLAND,
}
_MAIN_MODES: dict[int, NavState] = {
    1: NavState.MANUAL,
    2: NavState.ALTCTL,
    3: NavState.POSCTL,
    5: NavState.ACRO,
    6: NavState.OFFBOARD,
    7: NavState.STAB,
}


def _as_int(value: float) -> int:
    return int(value) if math.isfinite(value) else 0


def decode_set_mode(param1: float, param2: float, param3: float) -> NavState | None:
    """Nav state requested by DO_SET_MODE(base_mode, main, sub); None = no change (ACCEPTED).

    Raises UnsupportedAutoModeError for AUTO sub modes PX4 rejects (READY, EXTERNALn here).
    """
    base = _as_int(param1)
    main = _as_int(param2)
    sub = _as_int(param3)
    if base & _CUSTOM:
        if main == 4:
            if sub == 0:
                return NavState.AUTO_MISSION
            state = _AUTO_SUBS.get(sub)
            if state is None:
                raise UnsupportedAutoModeError(f"Unsupported auto mode {sub}")
            return state
        if main == 3 and sub == 2:
            return NavState.POSITION_SLOW
        return _MAIN_MODES.get(main)
    # Legacy base-mode decoding.
    if base & _AUTO:
        return NavState.AUTO_MISSION
    if base & _MANUAL_INPUT:
        if base & _GUIDED:
            return NavState.POSCTL
        if base & _STABILIZE:
            return NavState.STAB
        return NavState.MANUAL
    return None
