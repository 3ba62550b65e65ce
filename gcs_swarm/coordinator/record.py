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


def session_track(session: CoordinatorSession) -> Track | None:
    """Track over the RUN phase: t_s (T,), pos/vel (T, N, 3) with vehicle k-1 = system id k,
    alive (T, N) where a vehicle took part in the partition at that tick. None if the task
    never ran (no rows)."""
    rows = session.stats.rows
    n = session.mission.vehicles.count
    if not rows:
        return None
    times = sorted({r.t_s for r in rows})
    index = {t: k for k, t in enumerate(times)}
    pos = np.full((len(times), n, 3), np.nan)
    vel = np.zeros((len(times), n, 3))
    alive = np.zeros((len(times), n), dtype=bool)
    for r in rows:
        if not 1 <= r.sys_id <= n:
            continue  # a system id outside 1..count: cannot be a column of the track
        k, j = index[r.t_s], r.sys_id - 1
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
    return Track(np.asarray(times, dtype=float), pos, vel, alive)


def final_centroids(session: CoordinatorSession) -> FloatArray:
    """(N, 3) C_Vi of the last control tick (NaN for vehicles not in it)."""
    n = session.mission.vehicles.count
    out = np.full((n, 3), np.nan)
    cmd = session.stats.last_command
    if cmd is not None:
        for row, sid in enumerate(cmd.sys_ids):
            if 1 <= sid <= n:
                out[sid - 1] = cmd.centroid_m[row]
    return out
