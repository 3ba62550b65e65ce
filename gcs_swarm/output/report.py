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
from gcs_swarm.output.coverage_map import coverage_map_for, distance_flown_m, field_footprint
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
    released: tuple[int, ...] = (),
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """DESIGN.md's summary.json fields (plus `extra`). ``released``: system ids out of the
    task at the end on purpose (landed or sent home by the operator): not lost."""
    alive_end = track.alive[-1]
    ids = track.system_ids
    lost = [ids[i] for i in np.flatnonzero(~alive_end) if ids[i] not in released]
    summary: dict[str, Any] = {
        "mission": mission.name,
        "vehicles": mission.vehicles.count,
        "completed": completed,
        "duration_s": float(track.t_s[-1]),
        "coverage_fraction": coverage_fraction(mission, motion, track),
        "min_separation_m": min_separation_m(track),
        # issue 16: a separation below d_c (eq. 37's repulsion distance) is flagged
        "separation_below_d_c": bool(min_separation_m(track)
                                     < mission.control.repulsion_distance_m),
        "max_speed_mps": max_speed_m_s(track),
        "vehicles_lost": lost,
        "final_cvt_error_m": cvt_error_m(track.pos_m[-1][alive_end], final_centroid_m[alive_end]),
    }
    if track.yaw_enu_rad is not None:  # a flight: the headings commanded (compass degrees)
        compass = np.round(np.degrees(np.pi / 2 - track.yaw_enu_rad) % 360.0, 6)
        summary["headings_deg"] = sorted({float(h) for h in compass})
    summary.update(field_summary(mission, track))
    summary.update(extra or {})
    return summary


def field_summary(mission: Mission, track: Track) -> dict[str, Any]:
    """For tasks with a ground field: ``widest_gap_m`` (widest uncovered patch of the field,
    m) and ``distance_flown_m`` ({system id: path length, m}); empty for other tasks."""
    cmap = coverage_map_for(mission, track)
    if cmap is None or len(track.t_s) == 0:
        return {}
    flown = distance_flown_m(track)
    return {
        "widest_gap_m": cmap.widest_gap_m,
        "distance_flown_m": {str(sid): float(d)
                             for sid, d in zip(track.system_ids, flown, strict=True)},
    }


def write_outputs(
    out_dir: Path,
    mission: Mission,
    motion: RegionMotion,
    track: Track,
    summary: dict[str, Any],
    *,
    cost: tuple[np.ndarray, np.ndarray] | None = None,
    cell_snapshots: list | None = None,
    tlog_path: Path | None = None,
) -> list[Path]:
    """Write summary.json, trajectory.csv and the plots; returns the files written.

    Tasks with a ground field also get the coverage report (coverage_map.png, the paper's
    figures 20-25 and report.html); ``tlog_path`` (a `fly` run's flight.tlog) adds attitude
    and thrust to it. The figures are drawn on both cores (`gcs_swarm.output.render`).
    """
    from gcs_swarm.output.render import render

    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_summary(out_dir, summary), write_trajectory(out_dir, track)]
    sweep = motion if isinstance(motion, SweepMotion) else None
    t_end = float(track.t_s[-1])
    regions = [] if sweep is not None else [motion.region_at(0.0)]
    if sweep is None and motion.end_s != 0.0:
        regions.append(motion.region_at(t_end))
    name = mission.name
    bound = None
    if mission.control.law != "linear":
        bound = bounded_law_max_speed(mission.control.gain_diag)
    norms_title = (f"{name}: control input norms" if track.vel_source == "command"
                   else f"{name}: speeds (telemetry)")
    jobs: list[tuple[Path, Any]] = [
        (out_dir / "trajectories_3d.png",
         lambda: plots.plot_trajectories_3d(out_dir / "trajectories_3d.png", track, regions,
                                            f"{name}: trajectories", sweep)),
        (out_dir / "control_norms.png",
         lambda: plots.plot_control_norms(out_dir / "control_norms.png", track, norms_title,
                                          bound)),
    ]
    if cost is not None:
        t_cost, h_cost = cost
        jobs.append((out_dir / "cost.png",
                     lambda: plots.plot_cost(out_dir / "cost.png", t_cost, h_cost,
                                             f"{name}: locational cost H (eq. 8)")))
    if cell_snapshots:
        snaps = cell_snapshots
        jobs.append((out_dir / "voronoi_cells.png",
                     lambda: plots.plot_cells(out_dir / "voronoi_cells.png", snaps)))
    report = field_report_figures(out_dir, mission, track, summary, tlog_path)
    figures = report[0] if report is not None else []
    files.extend(render([*jobs, *((png, draw) for _, png, draw in figures)]))
    if report is not None:
        from gcs_swarm.output.report_html import write_page

        files.append(write_page(out_dir, summary, *report))
    return files


def field_report_figures(out_dir: Path, mission: Mission, track: Track,
                         summary: dict[str, Any], tlog_path: Path | None = None,
                         ) -> tuple[list[Any], list[str]] | None:
    """The coverage report's figures (not drawn) and notes of a field task (None for other
    tasks or an empty track)."""
    from gcs_swarm.output.report_html import report_figures  # pymavlink + figures: on use
    from gcs_swarm.output.tlog_reader import read_flight_attitude

    spec = field_footprint(mission)
    cmap = coverage_map_for(mission, track)
    if spec is None or cmap is None or len(track.t_s) == 0:
        return None
    flight = None
    if tlog_path is not None and Path(tlog_path).is_file():
        flight = read_flight_attitude(tlog_path)
    return report_figures(out_dir, summary, track, cmap, spec[0], spec[1], flight)


def write_field_report(out_dir: Path, mission: Mission, track: Track, summary: dict[str, Any],
                       tlog_path: Path | None = None) -> list[Path]:
    """The coverage report of a field task (no files for other tasks or an empty track)."""
    from gcs_swarm.output.render import render
    from gcs_swarm.output.report_html import write_page

    report = field_report_figures(out_dir, mission, track, summary, tlog_path)
    if report is None:
        return []
    figures, notes = report
    pngs = render([(png, draw) for _, png, draw in figures])
    return [*pngs, write_page(out_dir, summary, figures, notes)]
