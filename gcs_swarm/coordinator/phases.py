"""The words of the phase machine, shared by the mission policy (`policy`), the per-vehicle
lifecycle (`lifecycle`) and the app: mission phases, their configuration, and a log event.

CONNECT (all vehicles or a quorum, with a timeout) -> PREFLIGHT (position, home, battery,
GPS/pre-arm health, the failsafe parameters read, set and reported) -> ARM -> TAKEOFF (to the
mission altitude, staggered vertically or in time between vehicles that start close together)
-> OFFBOARD (setpoints stream first, then the mode switch: PX4's order) -> JOIN (the control
law over F(0) until the vehicles are near their centroids) -> RUN (the task clock runs) ->
END (the mission's end action: land, rtl or hold) -> DONE, or ABORTED.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Literal

from gcs_swarm.survey.schedule import SURVEY_SETTLE_S

Level = Literal["info", "warning", "error"]


class Phase(enum.Enum):
    """Mission phases, in order."""

    CONNECT = "connect"
    PREFLIGHT = "preflight"
    ARM = "arm"
    TAKEOFF = "takeoff"
    OFFBOARD = "offboard"
    JOIN = "join"
    RUN = "run"
    END = "end"
    DONE = "done"
    ABORTED = "aborted"


@dataclass(frozen=True)
class PhaseConfig:
    """Timeouts (s), thresholds and take-off staggering of the phase machine."""

    connect_timeout_s: float = 30.0
    quorum: int | None = None  # None: every vehicle of the mission
    preflight_timeout_s: float = 10.0
    min_battery_pct: float = 30.0
    critical_battery_pct: float = 10.0
    arm_timeout_s: float = 5.0
    takeoff_timeout_s: float = 60.0
    takeoff_tolerance_m: float = 0.3
    min_takeoff_alt_m: float = 2.0
    stagger: Literal["vertical", "temporal"] = "vertical"
    stagger_radius_m: float = 3.0
    stagger_dz_m: float = 1.0
    stagger_dt_s: float = 4.0
    stream_lead_s: float = 0.5  # > 2 Hz stream well before OFFBOARD (PX4 docs)
    offboard_timeout_s: float = 5.0
    #: how many times the switch to the setpoint mode is sent before a vehicle is dropped
    offboard_tries: int = 3
    #: an accepted mode switch that has not shown in HEARTBEAT after this long is resent, s
    offboard_recheck_s: float = 3.0
    join_tolerance_m: float = 0.5
    join_timeout_s: float = 60.0
    link_timeout_s: float = 3.0
    #: set each vehicle's setpoint-loss failsafe at preflight so that a coordinator that dies
    #: leaves it hovering where it is (the autopilot strategy knows the parameters: PX4
    #: COM_OBL_RC_ACT = Hold, where PX4's default falls back to RTL without RC, which climbs
    #: and flies home). False: read them and leave the vehicle's settings alone.
    hold_on_link_loss: bool = True
    end_timeout_s: float = 120.0
    #: a survey's RUN ends this long (task s) after F(t) has stopped at its path's end, so
    #: that the vehicles, which lag F a little, see the last lane's end
    survey_settle_s: float = SURVEY_SETTLE_S


@dataclass(frozen=True)
class Event:
    """One line of the mission log: mission-clock time, phase, level and text."""

    t_s: float
    phase: Phase
    level: Level
    text: str
