"""`gcs-swarm plan MISSION --out DIR`: preview a survey before flying it.

Writes ``plan.png`` (see `plan_figure`) and ``plan.geojson`` (a WGS-84 FeatureCollection for
QGIS / geojson.io; features carry a ``role``: field, exclusion, obstacle, path), and prints
a summary: area, lanes, path length, duration and the energy per vehicle (`energy`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
from numpy.typing import ArrayLike
from rich.console import Console
from rich.markup import escape
from shapely.geometry import Polygon

from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_COMPLETED, MissionError
from gcs_swarm.mission.domain import Mission, Origin, SurveyTask
from gcs_swarm.survey.antimeridian import line_geometry, polygon_geometry
from gcs_swarm.survey.detail import SIMPLIFY_TOL_M
from gcs_swarm.survey.energy import estimate_energy
from gcs_swarm.survey.keep_outs import flown_over
from gcs_swarm.survey.mission_plan import plan_for_mission
from gcs_swarm.survey.planner import SurveyPlan

# PX4 SITL's default home (Zurich), used to place a local-frame mission on the map
SITL_ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def _lonlat(origin: Origin, pts_m: ArrayLike, up_m: float = 0.0) -> list[list[float]]:
    """ENU (k, 2) points -> GeoJSON [lon, lat] (plus altitude AMSL when ``up_m`` is given)."""
    pts = np.atleast_2d(np.asarray(pts_m, dtype=float))
    lat, lon, alt = pymap3d.enu2geodetic(pts[:, 0], pts[:, 1], np.full(len(pts), up_m),
                                         origin.lat_deg, origin.lon_deg, origin.alt_m)
    out = np.column_stack([lon, lat, alt]) if up_m else np.column_stack([lon, lat])
    return [[round(float(c), 9) for c in row] for row in out]


def _ring(origin: Origin, outline_m: ArrayLike) -> list[list[float]]:
    ring = _lonlat(origin, outline_m)
    return [*ring, ring[0]]


def _feature(role: str, geometry: dict[str, Any], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"role": role, **props}, "geometry": geometry}


def _origin_source(origin: Origin | None) -> str:
    """Where the GeoJSON's origin came from, in words."""
    if origin is None:
        return "PX4 SITL default home (local-frame mission without an origin)"
    if origin.source == "field":
        return "the field's first vertex (no origin in the mission)"
    return "mission"


def plan_geojson(mission: Mission, plan: SurveyPlan) -> dict[str, Any]:
    """The plan as a WGS-84 GeoJSON FeatureCollection (a dict ready for `json.dump`)."""
    task = plan.task
    origin = mission.origin or SITL_ORIGIN
    features = [_feature("field", polygon_geometry(_ring(origin, task.field_m)))]
    for k, zone in enumerate(task.exclusions_m):
        features.append(_feature("exclusion", polygon_geometry(_ring(origin, zone)), index=k))
    for k, obs in enumerate(task.obstacles):
        outline = np.asarray(obs.outline_m)
        geom: dict[str, Any] = (
            {"type": "Point", "coordinates": _lonlat(origin, outline[:1])[0]}
            if len(outline) < 3
            else polygon_geometry(_ring(origin, outline))
        )
        features.append(_feature("obstacle", geom, index=k, height_m=obs.height_m,
                                 inflate_m=obs.inflate_m,
                                 flown_over=flown_over(obs, task.altitude_m)))
    features.append(_feature(
        "path",
        line_geometry(_lonlat(origin, plan.path_m[:, :2], up_m=task.altitude_m)),
        lanes=plan.lane_count, length_m=round(plan.path_length_m, 3),
        altitude_agl_m=task.altitude_m))
    props: dict[str, Any] = {
        "mission": mission.name,
        "footprint_width_m": task.footprint_width_m,
        "altitude_m": task.altitude_m,
        "origin": {"lat": origin.lat_deg, "lon": origin.lon_deg, "alt": origin.alt_m},
        "origin_source": _origin_source(mission.origin),
        "swath_width_m": plan.swath_width_m,
        "heading_deg": plan.heading_deg,
        "lane_count": plan.lane_count,
        "turn_count": plan.turn_count,
        "swath_length_m": round(plan.swath_length_m, 3),
        "path_length_m": round(plan.path_length_m, 3),
        "uncovered_m2": round(plan.uncovered_m2, 6),
        "boundary_vertices": plan.boundary_vertices[0],
        "planned_vertices": plan.boundary_vertices[1],
        "simplify_tolerance_m": SIMPLIFY_TOL_M,
        "duration_s": round(plan.duration_s, 3),
        "detour_count": plan.detour_count,
        "keep_outs_split": plan.holes_split,
    }
    return {"type": "FeatureCollection", "properties": props, "features": features}


def _coverage_words(plan: SurveyPlan) -> str:
    """Whether F(t) sweeps the whole target (the planner's exact check), in words."""
    if plan.gap_free:
        return "F(t) sweeps all of it (checked exactly)"
    share = plan.uncovered_m2 / max(plan.target.area, 1e-9)
    return (f"{plan.uncovered_m2:.2f} m^2 ({share:.2%}) left unswept: a keep-out hides it "
            "from every lane F's centre may fly")


def _keep_out_words(plan: SurveyPlan) -> list[str]:
    """A line on the keep-outs inside the field, if any: detoured round or split round,
    whichever plan flies faster (`keep_outs.HoleRule`)."""
    if plan.detour_count == 0 and plan.holes_split == 0:
        return []
    detours = f"{plan.detour_count} detour{'s' if plan.detour_count != 1 else ''}"
    return [f"  keep-outs         {detours} on the lanes, the field split round "
            f"{plan.holes_split} keep-out{'s' if plan.holes_split != 1 else ''} inside it "
            "(whichever flies faster)"]


def _simplified_words(plan: SurveyPlan) -> list[str]:
    """A line on the simplification of a detailed boundary (`survey.detail`), if any."""
    full, used = plan.boundary_vertices
    if used >= full:
        return []
    return [f"  boundary          {full} vertices, lanes laid over {used} (simplified within "
            f"{SIMPLIFY_TOL_M:g} m and grown by it, so it holds the whole field; coverage "
            "checked against every vertex)"]


def summary_lines(mission: Mission, plan: SurveyPlan) -> list[str]:
    """The printed summary: area, lanes, path length, duration, energy per vehicle."""
    task = plan.task
    field = Polygon(task.field_m)
    energy = estimate_energy(plan.duration_s)
    verdict = "ok" if energy.fits else "exceeds the usable capacity"
    return [
        f"{mission.name}: survey with {mission.vehicles.count} vehicles",
        f"  field area        {field.area / 1e4:.3f} ha ({field.area:.0f} m^2), to cover "
        f"{plan.target.area:.0f} m^2 after headland, exclusions and obstacles",
        f"  swath             {plan.swath_width_m:.2f} m ({mission.vehicles.count} x "
        f"{task.footprint_width_m:g} m footprint, {task.side_overlap:.0%} side overlap), "
        f"heading {plan.heading_deg:.1f}°",
        f"  lanes             {plan.lane_count} ({plan.turn_count} turns), "
        f"{plan.swath_length_m:.1f} m of lanes",
        f"  path length       {plan.path_length_m:.1f} m at {task.speed_m_s:g} m/s",
        f"  coverage          {_coverage_words(plan)}",
        *_keep_out_words(plan),
        *_simplified_words(plan),
        f"  duration          {plan.duration_s:.0f} s ({plan.duration_s / 60:.1f} min)",
        f"  energy / vehicle  {energy.energy_wh:.1f} Wh of a {energy.battery_wh:g} Wh pack "
        f"({energy.battery_fraction:.0%}; {verdict}; hover-power model, see "
        "gcs_swarm/survey/energy.py)",
    ]


def plan_mission(mission: Mission, out_dir: str, console: Console) -> int:
    """Plan a loaded survey mission, write plan.png and plan.geojson, print the summary."""
    from gcs_swarm.survey.plan_figure import draw_plan  # matplotlib: load on use

    task = mission.task
    if not isinstance(task, SurveyTask):
        raise MissionError(mission.source, None, "task",
                           f"`plan` needs a survey task, not a {type(task).__name__}")
    starts = np.asarray(mission.vehicles.initial_positions_m)
    plan = plan_for_mission(mission)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    draw_plan(plan, starts, out / "plan.png", mission.name)
    with (out / "plan.geojson").open("w") as fh:
        json.dump(plan_geojson(mission, plan), fh, indent=1)
    for line in summary_lines(mission, plan):
        console.print(escape(line), highlight=False)
    return EXIT_COMPLETED


def run_plan(mission_path: str, out_dir: str, quiet: bool = False) -> int:
    """`gcs-swarm plan MISSION --out DIR`: exit 0 on success, 2 on a bad mission file."""
    from gcs_swarm.mission.loader import load_mission

    err = Console(stderr=True)
    try:
        mission = load_mission(mission_path)
        return plan_mission(mission, out_dir, Console(quiet=quiet))
    except MissionError as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return EXIT_BAD_INPUT


__all__ = ["SITL_ORIGIN", "plan_geojson", "plan_mission", "run_plan", "summary_lines"]

