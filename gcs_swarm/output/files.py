"""Writers for DESIGN.md's run outputs: summary.json and trajectory.csv."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs_swarm.output.metrics import Track

TRAJECTORY_HEADER = "t,vehicle,x,y,z,vx,vy,vz"


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


def write_summary(out_dir: Path, summary: dict[str, Any]) -> Path:
    """Write summary.json (non-finite numbers become null, as JSON has no NaN)."""
    path = out_dir / "summary.json"
    path.write_text(json.dumps(_json_safe(summary), indent=2) + "\n")
    return path


def write_trajectory(out_dir: Path, track: Track) -> Path:
    """Write trajectory.csv: one row per live vehicle per logged tick, mission frame ENU."""
    ids = np.asarray(track.system_ids, dtype=int)
    tt, vv = np.nonzero(track.alive)
    rows = np.column_stack([track.t_s[tt], ids[vv], track.pos_m[tt, vv], track.vel_m_s[tt, vv]])
    path = out_dir / "trajectory.csv"
    with path.open("w") as fh:
        fh.write(TRAJECTORY_HEADER + "\n")
        np.savetxt(fh, rows, fmt=["%.4f", "%d", "%.5f", "%.5f", "%.5f", "%.5f", "%.5f", "%.5f"],
                   delimiter=",")
    return path


def read_trajectory(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Read trajectory.csv back: (t (K,), vehicle (K,), pos (K, 3), vel (K, 3))."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1].astype(int), data[:, 2:5], data[:, 5:8]
