"""A flown session's log as the `Track` the shared output code reads (pure; no I/O).

`fly` and `simulate` write the same summary.json and plots through `gcs_swarm.output`; this
module only turns the session's telemetry rows (task time, system id, mission-frame ENU
position and velocity from the vehicles' own LOCAL_POSITION_NED) into arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.output.metrics import Track

from .session import CoordinatorSession

FloatArray = NDArray[np.float64]


def flown_ids(session: CoordinatorSession) -> list[int]:
    """The system ids the outputs name, ascending: every vehicle chosen for the mission,
    every one with telemetry rows, and the built-in simulator's (expected) ones."""
    ids = {r.sys_id for r in session.stats.rows} | set(session.phases.plans)
    return sorted(ids | (session.fleet.expected_ids or set()))


def session_track(session: CoordinatorSession) -> Track | None:
    """Track over the RUN phase: t_s (T,), pos/vel (T, N, 3), column k the vehicle
    ``flown_ids(session)[k]``, alive (T, N) where a vehicle took part in the partition at
    that tick. None if the task never ran (no rows)."""
    rows = session.stats.rows
    if not rows:
        return None
    ids = flown_ids(session)
    n = len(ids)
    column = {sid: j for j, sid in enumerate(ids)}
    times = sorted({r.t_s for r in rows})
    index = {t: k for k, t in enumerate(times)}
    pos = np.full((len(times), n, 3), np.nan)
    vel = np.zeros((len(times), n, 3))
    alive = np.zeros((len(times), n), dtype=bool)
    for r in rows:
        k, j = index[r.t_s], column[r.sys_id]
        pos[k, j], vel[k, j], alive[k, j] = r.pos_m, r.vel_m_s, True
    # dead slots keep the last known position so plots of the track stay continuous
    for j in range(n):
        last = None
        for k in range(len(times)):
            if alive[k, j]:
                last = pos[k, j]
            elif last is not None:
                pos[k, j] = last
    pos = np.nan_to_num(pos, nan=0.0)
    t_s = np.asarray(times, dtype=float)
    yaw = None
    changes = session.stats.yaw_changes
    if changes:  # each tick's commanded heading: the last change at or before it
        at = np.array([c[0] for c in changes])
        change = np.clip(np.searchsorted(at, t_s, side="right") - 1, 0, len(changes) - 1)
        yaw = np.array([c[1] for c in changes])[change]
    return Track(t_s, pos, vel, alive, tuple(ids), "telemetry", yaw)


def final_centroids(session: CoordinatorSession, sys_ids: list[int]) -> FloatArray:
    """(N, 3) C_Vi of the last control tick, row k for ``sys_ids[k]`` (NaN for vehicles not
    in it)."""
    out = np.full((len(sys_ids), 3), np.nan)
    row_of = {sid: k for k, sid in enumerate(sys_ids)}
    cmd = session.stats.last_command
    if cmd is not None:
        for row, sid in enumerate(cmd.sys_ids):
            if sid in row_of:
                out[row_of[sid]] = cmd.centroid_m[row]
    return out
