"""What the live page draws, as JSON-ready dicts built from a running session (no I/O).

Two messages, both in the mission frame (x east, y north, z up, m; the page places them on the
map, `static/app.js`):

* ``scene(...)``: what changes rarely: the mission's frame and origin, the field outline and
  its exclusions, a survey's obstacles, F(t)'s planned path (its centre over the task), the
  coverage grid's geometry. Rebuilt when `scene_key` changes (a survey
  re-plan).
* ``state(...)``: the live part, at the stream's rate: phase and times, F(t) now, the latest
  tick's Voronoi cells and centroids, every vehicle (position, heading, status, trail and the
  side panel's telemetry), the covered area, the event log's tail.

Everything is read from the session and its fleet as the terminal view reads it
(`coordinator.view`); nothing here keeps a copy of the vehicles' state.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.coordinator.lifecycle import VehicleLifecycle, VehicleState
from gcs_swarm.coordinator.link_quality import LinkQuality
from gcs_swarm.coordinator.loop import TickCommand
from gcs_swarm.coordinator.phases import Event, Phase
from gcs_swarm.coordinator.session import CoordinatorSession, TickRows
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import partition_swarm
from gcs_swarm.mission.domain import Mission, Origin, PathTask, SurveyTask
from gcs_swarm.vehicles.proxy import VehicleProxy

from .coverage import LiveCoverage

FloatArray = NDArray[np.float64]

PATH_SAMPLES = 200  # F(t) centre samples along the task, for the planned path
TRAIL_S = 30.0  # task seconds of trail per vehicle
TRAIL_POINTS = 60  # at most this many points per trail
LOG_EVENTS = 40  # the event log's last lines sent
DECIMALS = 3  # mm: far below the page's 0.5 m accuracy


def _xy(pts: Any) -> list[list[float]]:
    """(k, >=2) points as [[x, y], ...] rounded to mm."""
    a = np.atleast_2d(np.asarray(pts, dtype=float))
    return np.round(a[:, :2], DECIMALS).tolist()  # type: ignore[no-any-return]


def _num(v: float | None, decimals: int = DECIMALS) -> float | None:
    """A finite float rounded, or None (JSON has no inf or NaN)."""
    if v is None or not math.isfinite(v):
        return None
    return round(float(v), decimals)


def scene_key(session: CoordinatorSession) -> Hashable:
    """Changes whenever ``scene`` would: F(t)'s motion (a survey re-plans it)."""
    loop = session.loop
    replans = len(loop.replanner.replans) if loop.replanner is not None else 0
    return id(loop.motion), loop.motion.end_s, replans, session.fleet.mission_origin


def scene(session: CoordinatorSession, coverage: LiveCoverage | None) -> dict[str, Any]:
    """The rarely changing part (module docstring) of a live session; the server adds its
    own part (the tile layer)."""
    return scene_of(session.mission, session.loop.motion, session.fleet.mission_origin,
                    coverage)


def scene_of(mission: Mission, motion: RegionMotion, origin: Origin | None,
             coverage: LiveCoverage | None) -> dict[str, Any]:
    """The scene of ``mission`` flown with F(t) = ``motion`` about ``origin`` (a live session's
    or a recorded run's)."""
    task = mission.task
    field: list[list[float]] | None = None
    exclusions: list[list[list[float]]] = []
    obstacles: list[dict[str, Any]] = []
    if isinstance(task, SurveyTask):
        field = _xy(task.field_m)
        exclusions = [_xy(z) for z in task.exclusions_m]
        obstacles = [{"outline_m": _xy(o.outline_m), "inflate_m": o.inflate_m,
                      "height_m": o.height_m} for o in task.obstacles]
    elif isinstance(task, PathTask) and task.field_m is not None:
        field = _xy(task.field_m)
    end = motion.end_s if motion.end_s is not None else mission.duration_s
    times = np.linspace(0.0, max(float(end), 0.0), PATH_SAMPLES)
    path = np.array([motion.region_at(float(t)).vertices_m.mean(axis=0) for t in times])
    start = np.asarray(mission.vehicles.initial_positions_m, dtype=float)
    pts = [path[:, :2], start[:, :2], motion.region_at(0.0).vertices_m[:, :2]]
    if field is not None:
        pts.append(np.asarray(field))
    allpts = np.vstack(pts)
    return {
        "type": "scene",
        "mission": mission.name,
        "frame": mission.frame,
        "origin": None if origin is None else {
            "lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_m": origin.alt_m},
        "field_m": field,
        "exclusions_m": exclusions,
        "obstacles": obstacles,
        "path_m": _xy(path),
        "bounds_m": np.round(np.concatenate([allpts.min(axis=0), allpts.max(axis=0)]),
                             DECIMALS).tolist(),
        "coverage_grid": None if coverage is None else coverage.grid_json(),
        "vehicle_count": mission.vehicles.count,
    }


def cells_of(session: CoordinatorSession, cmd: TickCommand) -> list[dict[str, Any]]:
    """The Voronoi cells (top view) and centroids of the tick ``cmd`` over F(t) at its time,
    one per vehicle of the tick."""
    return cells_json(session.loop.motion.region_at(cmd.t_s), cmd.sys_ids, cmd.pos_m,
                      cmd.centroid_m)


def cells_json(region: PlanarRegion, sys_ids: Sequence[int], pos_m: FloatArray,
               centroid_m: FloatArray | None = None) -> list[dict[str, Any]]:
    """The Voronoi cells (top view) of vehicles ``sys_ids`` at ``pos_m`` (N, 3) over
    ``region``, with their centroids (the partition's own when ``centroid_m`` is None)."""
    if not len(sys_ids):
        return []
    part = partition_swarm(region, pos_m, want_cells=True)
    centroids = part.centroid_world_m if centroid_m is None else centroid_m
    out = []
    for k, sid in enumerate(sys_ids):
        ring_b = part.cell_vertices_b[k]
        ring = region.to_world(ring_b) if len(ring_b) else np.zeros((0, 3))
        out.append({"sys_id": sid, "cell_m": _xy(ring),
                    "centroid_m": np.round(centroids[k], DECIMALS).tolist()})
    return out


def vehicle_status(plan: VehicleLifecycle | None, lost: bool, armed: bool) -> str:
    """One word for the marker's colour: waiting (not chosen yet), starting (preflight to
    the switch into offboard), flying (flown by the control law), returning (the operator's
    or the end's land or RTL, still armed), landed (disarmed after the mission or out of
    it), lost (its link), out (dropped from the mission, still armed: see its warning)."""
    if plan is None:
        return "waiting"
    state = plan.state
    if lost:
        return "lost"
    if state is VehicleState.MEMBER:
        return "flying"
    if state in (VehicleState.DROPPED, VehicleState.RETURNED, VehicleState.LANDED):
        if not armed:
            return "landed"
        return "returning" if plan.released or state is VehicleState.RETURNED else "out"
    return "starting"


def heading_deg(v: VehicleProxy) -> float | None:
    """Compass heading (deg clockwise from north) of the vehicle's nose, from its attitude
    in the mission frame; None before any attitude."""
    rot = v.rot_enu_flu
    if rot is None:
        return None
    yaw_enu = math.atan2(float(rot[1, 0]), float(rot[0, 0]))  # body x in ENU
    return round(90.0 - math.degrees(yaw_enu), 1) % 360.0  # (359.99 is 0.0, not 360.0)


def trails(rows: TickRows, rate_hz: float, ids: list[int],
           upto: int | None = None) -> dict[int, list[list[float]]]:
    """Each vehicle's positions (top view) over the last TRAIL_S task seconds of the
    trajectory log ``rows`` (logged at ``rate_hz``; ``upto``: its ticks before this index
    only), at most TRAIL_POINTS each."""
    n = rows.tick_count if upto is None else min(upto, rows.tick_count)
    start = max(n - math.ceil(TRAIL_S * rate_hz) - 1, 0)
    window = rows.ticks_from(start)[: n - start]
    stride = max(1, len(window) // TRAIL_POINTS)
    picked = window[::-1][::stride][::-1]  # (the latest tick always in)
    out: dict[int, list[list[float]]] = {sid: [] for sid in ids}
    for _t, tick_ids, pos, _vel in picked:
        for row, sid in enumerate(tick_ids):
            trail = out.get(sid)
            if trail is not None:
                trail.append([round(float(pos[row, 0]), DECIMALS),
                              round(float(pos[row, 1]), DECIMALS)])
    return out


def events_json(events: Sequence[Event]) -> list[dict[str, Any]]:
    """The event log's last LOG_EVENTS lines."""
    return [{"t_s": round(e.t_s, 2), "phase": e.phase.value, "level": e.level, "text": e.text}
            for e in events[-LOG_EVENTS:]]


def state(session: CoordinatorSession, now_s: float, *, link_quality: LinkQuality | None,
          coverage: LiveCoverage | None, cells: list[dict[str, Any]] | None = None
          ) -> dict[str, Any]:
    """The live part at mission time ``now_s`` (module docstring). ``cells``: the latest
    tick's (`cells_of`), when the caller already has them for this tick."""
    ph = session.phases
    fleet = session.fleet
    length_s = ph.task_length_s
    task_s = min(ph.task_time_s(now_s), length_s)
    progress = 1.0 if ph.completed else (
        min(1.0, task_s / length_s) if ph.phase is Phase.RUN and length_s > 0 else 0.0)
    cmd = session.stats.last_command
    if cells is None:
        cells = cells_of(session, cmd) if cmd is not None else []
    ids = sorted(set(fleet.vehicles) | set(ph.plans))
    trail = trails(session.stats.rows, session.mission.control.rate_hz, ids)
    vehicles = []
    for sid in ids:
        v = fleet.vehicles.get(sid)
        plan = ph.plans.get(sid)
        if v is None:
            continue
        pos = v.pos_enu_m
        vel = v.vel_enu_m_s
        counts = link_quality.of(sid) if link_quality is not None else None
        pct = v.battery.remaining_pct
        vehicles.append({
            "sys_id": sid,
            "pos_enu_m": None if pos is None else np.round(pos, DECIMALS).tolist(),
            "heading_deg": _num(heading_deg(v), 1),
            "status": vehicle_status(plan, sid in ph.lost_ids, v.armed),
            "state": None if plan is None else plan.state.value,
            "mode": v.mode.value,
            "armed": v.armed,
            "in_air": v.in_air,
            "alt_m": None if pos is None else _num(float(pos[2]), 2),
            "speed_m_s": None if vel is None else _num(float(np.linalg.norm(vel)), 2),
            "battery_pct": _num(pct, 0),
            "link_age_s": _num(v.link_age_s(now_s), 2),
            "loss_fraction": None if counts is None else _num(counts.loss_fraction, 4),
            "gps_ok": v.gps_ok,
            "position_boot_ms": v.position_boot_ms,
            "warning": None if plan is None else plan.dropped,
            "trail_m": trail.get(sid, []),
        })
    region = session.loop.motion.region_at(ph.task_time_s(now_s)) if ph.run_start_s is not None \
        else session.loop.motion.region_at(0.0)
    return {
        "type": "state",
        "t_s": round(now_s, 3),
        "phase": ph.phase.value,
        "task_s": round(task_s, 3),
        "task_length_s": _num(length_s, 1),
        "progress": round(progress, 4),
        "paused": ph.paused,
        "finished": ph.finished,
        "completed": ph.completed,
        "region_m": _xy(region.vertices_m),
        "cells_t_s": None if cmd is None else round(cmd.t_s, 3),
        "cells": cells,
        "vehicles": vehicles,
        "coverage": None if coverage is None else {
            "version": coverage.version, "covered_m2": round(coverage.covered_m2, 2),
            "fraction": round(coverage.fraction, 5)},
        "events_total": len(ph.events),
        "events": events_json(ph.events),
    }
