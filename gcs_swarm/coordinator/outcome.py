"""Where a run left its vehicles: each mission vehicle's last known state (landed, on the
ground, still airborne and in which mode, or out of contact) and one sentence for the operator
("3 vehicles landed", "1 vehicle landed, 2 still airborne (2: land accepted, landing on its
own; 3: offboard, its offboard-loss failsafe takes over)").

Pure: reads a session's fleet and phase plans at an explicit ``now_s`` (mission s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from gcs_swarm.vehicles.autopilots.base import FlightMode

from .session import CoordinatorSession

State = Literal["landed", "on the ground", "armed on the ground", "airborne", "no link"]

#: what a vehicle still in the air does once the coordinator is gone, by its last mode
_ON_ITS_OWN = {
    FlightMode.LAND: "landing on its own",
    FlightMode.RTL: "returning on its own",
    FlightMode.OFFBOARD: "its offboard-loss failsafe takes over",
    FlightMode.GUIDED: "its GCS-loss failsafe takes over",
    FlightMode.HOLD: "holding",
}
#: the same for an end command the vehicle accepted (its heartbeat, 1 Hz, may still show the
#: mode it had)
_ACCEPTED = {"land": "land accepted, landing on its own",
             "rtl": "return accepted, returning on its own", "hold": "hold accepted, holding"}


@dataclass(frozen=True)
class VehicleOutcome:
    """One vehicle at the end of a run: system id, state, last reported mode and, for one
    still airborne, what it does next (``fate``)."""

    sys_id: int
    state: State
    mode: FlightMode
    fate: str = ""

    @property
    def airborne(self) -> bool:
        """Still in the air (or of unknown state: no link), i.e. not safely down."""
        return self.state in ("airborne", "no link")


def vehicle_outcomes(session: CoordinatorSession, now_s: float) -> list[VehicleOutcome]:
    """The state of every vehicle of the mission (those the phase machine took; before it
    took any, every vehicle heard), by system id."""
    phases, vehicles = session.phases, session.fleet.vehicles
    ids = sorted(phases.plans) or sorted(vehicles)
    out = []
    for sid in ids:
        v = vehicles[sid]
        plan = phases.plans.get(sid)
        state: State
        if v.is_lost(now_s, phases.config.link_timeout_s):
            state = "no link"
        elif v.armed:
            state = "airborne" if v.in_air or not v.landed_state else "armed on the ground"
        elif plan is not None and plan.takeoff_cmd is not None:
            state = "landed"
        else:
            state = "on the ground"
        fate = ""
        if state == "airborne":
            end = None if plan is None else plan.end_cmd
            if end is not None and end.result is not None and end.result.ok:
                fate = _ACCEPTED.get(end.label, f"{end.label} accepted")
            else:
                fate = f"{v.mode.value}" + (f", {_ON_ITS_OWN[v.mode]}" if v.mode in _ON_ITS_OWN
                                            else "")
                if end is not None:
                    answer = "not acknowledged" if end.result is None else end.result_name
                    fate = f"{end.label} {answer}; {fate}"
        out.append(VehicleOutcome(sid, state, v.mode, fate))
    return out


def _count(n: int, what: str) -> str:
    return f"{n} vehicle{'s' if n != 1 else ''} {what}"


def describe(outcomes: list[VehicleOutcome]) -> str:
    """One sentence: how many vehicles ended in each state, naming the ones not down (with
    their mode and what they do next)."""
    if not outcomes:
        return "no vehicle connected"
    parts = []
    for state in ("landed", "on the ground", "armed on the ground"):
        n = sum(o.state == state for o in outcomes)
        if n:
            parts.append(_count(n, state))
    up = [o for o in outcomes if o.state == "airborne"]
    if up:
        detail = "; ".join(f"{o.sys_id}: {o.fate}" for o in up)
        parts.append(_count(len(up), f"still airborne ({detail})"))
    lost = [o.sys_id for o in outcomes if o.state == "no link"]
    if lost:
        parts.append(_count(len(lost), f"out of contact, state unknown ({lost})"))
    return ", ".join(parts)
