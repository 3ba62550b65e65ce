"""Turn a finished run (simulated or flown) into DESIGN.md's output files and plots."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gcs_swarm.coverage.control import bounded_law_max_speed
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.coverage.sweep import SweepMotion
from gcs_swarm.mission.domain import Mission
from gcs_swarm.output import plots
from gcs_swarm.output.files import write_summary, write_trajectory
from gcs_swarm.output.metrics import (
    Track,
    coverage_fraction,
    cvt_error_m,
    max_speed_m_s,
    min_separation_m,
)


def summarise(
    mission: Mission,
    motion: RegionMotion,
    track: Track,
    final_centroid_m: np.ndarray,
    *,
    completed: bool,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """DESIGN.md's summary.json fields (plus `extra`)."""
    alive_end = track.alive[-1]
    lost = [int(i) + 1 for i in np.flatnonzero(~alive_end)]
    summary: dict[str, Any] = {
        "mission": mission.name,
        "vehicles": mission.vehicles.count,
        "completed": completed,
        "duration_s": float(track.t_s[-1]),
        "coverage_fraction": coverage_fraction(mission, motion, track),
        "min_separation_m": min_separation_m(track),
        "max_speed_mps": max_speed_m_s(track),
        "vehicles_lost": lost,
        "final_cvt_error_m": cvt_error_m(track.pos_m[-1][alive_end], final_centroid_m[alive_end]),
    }
    summary.update(extra or {})
    return summary


def write_outputs(
    out_dir: Path,
    mission: Mission,
    motion: RegionMotion,
    track: Track,
    summary: dict[str, Any],
    *,
    cost: tuple[np.ndarray, np.ndarray] | None = None,
    cell_snapshots: list | None = None,
) -> list[Path]:
    """Write summary.json, trajectory.csv and the plots; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_summary(out_dir, summary), write_trajectory(out_dir, track)]
    sweep = motion if isinstance(motion, SweepMotion) else None
    t_end = float(track.t_s[-1])
    regions = [] if sweep is not None else [motion.region_at(0.0)]
    if sweep is None and motion.end_s != 0.0:
        regions.append(motion.region_at(t_end))
    files.append(plots.plot_trajectories_3d(out_dir / "trajectories_3d.png", track, regions,
                                            f"{mission.name}: trajectories", sweep))
    bound = None
    if mission.control.law != "linear":
        bound = bounded_law_max_speed(mission.control.gain_diag)
    files.append(plots.plot_control_norms(out_dir / "control_norms.png", track,
                                          f"{mission.name}: control input norms", bound))
    if cost is not None:
        files.append(plots.plot_cost(out_dir / "cost.png", cost[0], cost[1],
                                     f"{mission.name}: locational cost H (eq. 8)"))
    if cell_snapshots:
        files.append(plots.plot_cells(out_dir / "voronoi_cells.png", cell_snapshots))
    return files
