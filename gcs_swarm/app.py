"""The one place objects are wired: each CLI command's job, returning its exit code."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_COMPLETED, EXIT_NOT_COMPLETED, MissionError
from gcs_swarm.mission.domain import Mission
from gcs_swarm.mission.loader import load_mission_with_warnings

if TYPE_CHECKING:
    from gcs_swarm.output.metrics import Track
    from gcs_swarm.sim.kinematic import SimulationResult

SNAPSHOT_COUNT = 6


def load_or_report(path: str, err: Console) -> Mission | None:
    """Load a mission, printing its warnings; on a MissionError print it and return None."""
    try:
        mission, warnings = load_mission_with_warnings(path)
    except MissionError as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return None
    for warning in warnings:
        err.print(f"[yellow]warning:[/yellow] {escape(str(warning))}", highlight=False,
                  soft_wrap=True)
    return mission


def prepare_kernels(console: Console) -> None:
    """Compile or load the partition kernels now, saying so on a terminal: the first run
    after an install compiles them (several seconds), later runs load them (~0.5 s)."""
    from gcs_swarm.geometry import warm_up

    with console.status("loading the partition kernels (compiled on the first run after an "
                        "install)"):
        warm_up()


def run_check(path: str) -> int:
    """`gcs-swarm check`: validate only."""
    err = Console(stderr=True)
    mission = load_or_report(path, err)
    if mission is None:
        return EXIT_BAD_INPUT
    out = Console(soft_wrap=True)  # (long paths and lines: the terminal wraps, not rich)
    out.print(
        f"{path}: ok — {mission.name}: {mission.vehicles.count} vehicles, "
        f"{type(mission.task).__name__.removesuffix('Task').lower()} task, "
        f"{mission.duration_s:g} s",
        highlight=False,
    )
    for line in survey_facts(mission):
        out.print(f"  {line}", highlight=False)
    return EXIT_COMPLETED


def survey_facts(mission: Mission) -> list[str]:
    """What a survey's user checks before flying: where the field is and how big, the
    flight altitude, footprint and GSD (each also when derived from the others); nothing for
    other tasks."""
    import shapely

    from gcs_swarm.mission.domain import SurveyTask

    task = mission.task
    if not isinstance(task, SurveyTask):
        return []
    field = shapely.Polygon(task.field_m)
    where = f"centred {field.centroid.x:.1f} m east, {field.centroid.y:.1f} m north of the origin"
    origin = mission.origin
    if origin is not None:
        import pymap3d

        lat, lon, _ = pymap3d.enu2geodetic(field.centroid.x, field.centroid.y, 0.0,
                                           origin.lat_deg, origin.lon_deg, origin.alt_m)
        where = f"centred at {float(lat):.6f}, {float(lon):.6f}"
    gsd = "" if task.gsd_cm_px is None else f", GSD {task.gsd_cm_px:.2f} cm/px"
    return [f"field: {field.area / 1e4:.2f} ha, {where}",
            f"flight: {task.altitude_m:g} m above the field, footprint "
            f"{task.footprint_width_m:.1f} m{gsd}, {task.side_overlap:.0%} side overlap, "
            f"{task.speed_m_s:g} m/s"]


def _snapshot_times(mission: Mission) -> list[float]:
    return list(np.linspace(0.0, mission.duration_s, SNAPSHOT_COUNT))


def result_track(result: SimulationResult) -> Track:
    """The logged trajectories of a simulation as a Track."""
    from gcs_swarm.output.metrics import Track

    return Track(result.t_s, result.pos_m, result.vel_m_s, result.alive)


def run_simulate(path: str, out_dir: str, *, quiet: bool = False, paper: bool = False) -> int:
    """`gcs-swarm simulate`: the kinematic simulation of eq. 10 and its outputs, through
    fly's safety layer (``paper``: the paper's model, u_max only; `sim.kinematic`)."""
    from gcs_swarm.output.report import summarise, write_outputs  # matplotlib: load on use
    from gcs_swarm.sim.kinematic import paper_model, simulate

    err = Console(stderr=True)
    mission = load_or_report(path, err)
    if mission is None:
        return EXIT_BAD_INPUT
    console = Console(quiet=quiet)
    prepare_kernels(console)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TimeRemainingColumn(),
        console=console,
        disable=quiet or not console.is_terminal,
        transient=True,
    ) as progress:
        job = progress.add_task(f"simulating {mission.name}", total=1.0)
        result = simulate(
            mission,
            on_progress=lambda f: progress.update(job, completed=f),
            snapshot_times_s=_snapshot_times(mission),
            safety=paper_model(mission) if paper else None,
        )
    track = result_track(result)
    summary = summarise(mission, result.motion, track, result.centroid_m[-1],
                        completed=result.completed,
                        extra={"seed": mission.seed, "rate_hz": mission.control.rate_hz,
                               "separation_guard": not paper})
    snaps = [
        (s.t_s, s.region, s.partition.projected_b, s.partition.centroid_b)
        for s in result.snapshots
    ]
    files = write_outputs(Path(out_dir), mission, result.motion, track, summary,
                          cost=(result.t_s, result.cost), cell_snapshots=snaps)
    console.print(
        f"{mission.name}: {'completed' if result.completed else 'NOT completed'} in "
        f"{summary['duration_s']:.1f} s — coverage {summary['coverage_fraction']:.3f}, "
        f"min separation {summary['min_separation_m']:.2f} m, max speed "
        f"{summary['max_speed_mps']:.2f} m/s, final CVT error {summary['final_cvt_error_m']:.4f} m",
        highlight=False,
    )
    if summary["separation_below_d_c"]:
        d_c = mission.control.repulsion_distance_m
        Console(stderr=True).print(
            f"[yellow]warning:[/yellow] the closest two vehicles came "
            f"{summary['min_separation_m']:.3f} m apart, below d_c = {d_c:g} m "
            "(summary.json: separation_below_d_c)", highlight=False, soft_wrap=True)
    console.print(f"wrote {len(files)} files to {out_dir}", highlight=False)
    return EXIT_COMPLETED if result.completed else EXIT_NOT_COMPLETED
