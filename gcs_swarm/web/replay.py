"""`gcs-swarm watch OUT_DIR --web`: a finished `fly` run replayed on the live page.

The run's own outputs are the record: ``summary.json`` (the mission file flown, the mission
origin, the event log) and ``trajectory.csv`` (every vehicle's mission-frame position and
velocity at every tick of the task). The page gets the same messages as during the flight
(`state`), built from them as the replay's clock (task seconds, ``speed`` x wall time) moves
on: the vehicles where the trajectory has them, their cells over F(t) at that time, trails,
the ground covered so far, and the events logged up to then. The replay holds its last frame
at the end. What the record lacks is not made up: no mode, battery or link figures (null);
after a survey's first re-plan the F(t) drawn would be the first plan's, so none is drawn.

Commands are refused (a replay flies nothing).
"""

from __future__ import annotations

import bisect
import json
import re
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs_swarm.coordinator.operator import CommandReply, OperatorCommand
from gcs_swarm.coordinator.session import TickRows
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.errors import MissionError
from gcs_swarm.mission.domain import Mission, Origin, SurveyTask
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.files import read_trajectory
from gcs_swarm.task_motion import motion_for

from . import state as page_state
from .coverage import LiveCoverage

_EVENT = re.compile(r"^(?P<t>-?[\d.]+) (?P<phase>\w+) (?P<level>info|warning|error): "
                    r"(?P<text>.*)$", re.S)


class ReplayError(Exception):
    """The output directory is not a finished run that can be replayed (which file, why)."""


@dataclass(frozen=True)
class RecordedEvent:
    """One line of the run's event log (mission s, phase, level, text)."""

    t_s: float
    phase: str
    level: str
    text: str


@dataclass(frozen=True)
class Recording:
    """A finished run: its mission, F(t), origin, trajectory (as ticks) and events."""

    mission: Mission
    motion: RegionMotion
    origin: Origin | None
    rows: TickRows
    events: tuple[RecordedEvent, ...]
    #: task s from which F(t) is not the one flown (a survey's first re-plan), else None
    replanned_at_s: float | None
    #: mission s when the task began (the events' clock starts earlier)
    run_start_s: float


def load_recording(out_dir: Path, mission_path: Path | None = None) -> Recording:
    """Read a run's outputs; ReplayError saying which file is missing or wrong."""
    summary_path = out_dir / "summary.json"
    try:
        summary = json.loads(summary_path.read_text())
    except (OSError, ValueError) as exc:
        raise ReplayError(f"{summary_path}: not a finished run's summary ({exc})") from None
    path = mission_path or (Path(summary["mission_file"]) if summary.get("mission_file")
                            else None)
    if path is None:
        raise ReplayError(f"{summary_path} does not name the mission flown: give --mission")
    try:
        mission = load_mission(path)
    except MissionError as exc:
        raise ReplayError(str(exc)) from None
    try:
        t, ids, pos, vel = read_trajectory(out_dir / "trajectory.csv")
    except (OSError, ValueError) as exc:
        raise ReplayError(f"{out_dir / 'trajectory.csv'}: {exc}") from None
    rows = TickRows()
    order = np.lexsort((ids, t))
    t, ids, pos, vel = t[order], ids[order], pos[order], vel[order]
    starts = np.flatnonzero(np.r_[True, np.diff(t) != 0])
    for a, b in zip(starts, [*starts[1:], len(t)], strict=True):
        rows.add_tick(float(t[a]), tuple(int(i) for i in ids[a:b]), pos[a:b], vel[a:b])
    o = summary.get("mission_origin")
    origin = None if not o else Origin(o["lat_deg"], o["lon_deg"], o["alt_m"])
    events = []
    for line in summary.get("events", []):
        m = _EVENT.match(line)
        if m:
            events.append(RecordedEvent(float(m["t"]), m["phase"], m["level"], m["text"]))
    run_start = next((e.t_s for e in events if e.text == "phase run"), 0.0)
    replans = summary.get("survey_replans") or []
    replanned = min((r["requested_task_s"] for r in replans), default=None)
    motion = flown_motion(mission)
    return Recording(mission, motion, origin, rows, tuple(events), replanned, run_start)


def flown_motion(mission: Mission) -> RegionMotion:
    """F(t) as `fly` flew it before any re-plan: a survey's plan from the lane end nearest
    the team's start (as the control loop plans it), any other task's own motion."""
    if isinstance(mission.task, SurveyTask):
        from gcs_swarm.survey.mission_plan import plan_for_mission  # shapely: load on use

        return plan_for_mission(mission).motion
    return motion_for(mission.task, n_vehicles=mission.vehicles.count)


class ReplayFeed:
    """The page's messages of a `Recording` at task time ``task_s()``, which runs ``speed``
    task seconds per wall second (see the server's `Feed`)."""

    def __init__(self, rec: Recording, task_s: Callable[[], float], *,
                 speed: float = 1.0) -> None:
        self.rec = rec
        self.task_s = task_s
        self.speed = speed  # task s per wall s: the stream's period follows it
        self.coverage = LiveCoverage.for_mission(rec.mission, rec.motion)
        self._played = TickRows()  # the recorded ticks up to the replay's time
        ticks = rec.rows.ticks_from(0)
        self._times = [tick[0] for tick in ticks]
        self.end_s = self._times[-1] if self._times else 0.0
        self._ids = sorted({sid for tick in ticks for sid in tick[1]}
                           | set(range(1, rec.mission.vehicles.count + 1)))
        self._last_m: dict[int, np.ndarray] = {}  # each vehicle's latest played position

    @property
    def finished(self) -> bool:
        return self.task_s() >= self.end_s

    def wall_s(self, mission_s: float) -> float:
        return mission_s / self.speed

    def scene_key(self) -> Hashable:
        return id(self.rec)

    def scene(self) -> dict[str, Any]:
        return page_state.scene_of(self.rec.mission, self.rec.motion, self.rec.origin,
                                   self.coverage)

    def _play_to(self, task_s: float) -> int:
        """Append the recorded ticks up to ``task_s`` to the played log; its tick count."""
        n = bisect.bisect_right(self._times, task_s + 1e-9)
        done = self._played.tick_count
        for tick in self.rec.rows.ticks_from(done)[: max(n - done, 0)]:
            self._played.add_tick(*tick)
            for k, sid in enumerate(tick[1]):
                self._last_m[sid] = tick[2][k]
        return max(n, done)

    def state(self) -> dict[str, Any]:
        rec = self.rec
        task_s = min(self.task_s(), self.end_s)
        n = self._play_to(task_s)
        self.coverage.update(self._played)
        ticks = self._played.ticks_from(n - 1) if n else []
        ids_all = self._ids
        vehicles = []
        cells: list[dict[str, Any]] = []
        show_f = rec.replanned_at_s is None or task_s < rec.replanned_at_s
        region = rec.motion.region_at(task_s)
        if ticks:
            _t, ids, pos, vel = ticks[0]
            if show_f:
                cells = page_state.cells_json(region, ids, pos)
            here = {sid: k for k, sid in enumerate(ids)}
            trail = page_state.trails(self._played, rec.mission.control.rate_hz, ids_all)
            for sid in ids_all:
                k = here.get(sid)
                last = self._last_m.get(sid) if k is None else pos[k]
                vehicles.append({
                    "sys_id": sid,
                    "pos_enu_m": None if last is None else np.round(last, 3).tolist(),
                    "heading_deg": None,
                    "status": "flying" if k is not None else "out",
                    "state": None, "mode": None, "armed": None, "in_air": None,
                    "alt_m": None if last is None else round(float(last[2]), 2),
                    "speed_m_s": None if k is None else round(float(np.linalg.norm(vel[k])), 2),
                    "battery_pct": None, "link_age_s": None, "loss_fraction": None,
                    "gps_ok": None, "position_boot_ms": None, "warning": None,
                    "trail_m": trail.get(sid, []),
                })
        mission_s = rec.run_start_s + task_s
        done = task_s >= self.end_s
        # the log as far as the replay has come; at its end the whole log (the landing)
        events = list(rec.events) if done else [
            e for e in rec.events if e.t_s <= mission_s + 1e-9]
        return {
            "type": "state", "replay": True,
            "t_s": round(mission_s, 3), "phase": "replay" if not done else "replay end",
            "task_s": round(task_s, 3), "task_length_s": round(self.end_s, 1),
            "progress": round(task_s / self.end_s, 4) if self.end_s > 0 else 1.0,
            "paused": False, "finished": done, "completed": done,
            "region_m": page_state._xy(region.vertices_m) if show_f else [],
            # the recorded tick shown (trajectory.csv's time, 0.1 ms)
            "cells_t_s": round(float(ticks[0][0]), 4) if ticks else None,
            "cells": cells, "vehicles": vehicles,
            "coverage": {"version": self.coverage.version,
                         "covered_m2": round(self.coverage.covered_m2, 2),
                         "fraction": round(self.coverage.fraction, 5)},
            "events_total": len(events),
            "events": [{"t_s": round(e.t_s, 2), "phase": e.phase, "level": e.level,
                        "text": e.text} for e in events[-page_state.LOG_EVENTS:]],
        }

    def coverage_message(self) -> dict[str, Any]:
        return {"type": "coverage", **self.coverage.covered_json()}

    def advance(self) -> None:
        """Nothing: the replay moves only while a page watches it."""

    async def command(self, cmd: OperatorCommand) -> CommandReply:
        return CommandReply(False, f"{cmd.describe()}: refused: a replay flies nothing")

