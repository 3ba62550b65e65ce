"""Coverage report of a field run: PNG figures and one self-contained report.html.

Figures (matplotlib Agg, no screen): the ground coverage map, and the paper's figures 20-25
from the run: positions vs time, 3D and top-view paths over the field, speed norms, and, when
a flight.tlog exists, roll/pitch/yaw and normalised thrust. report.html embeds every image
as a base64 data URI and has no external CSS or JS, so it opens from disk with no server.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import Polygon as PolygonPatch
from numpy.typing import NDArray

from gcs_swarm.output.coverage_map import CoverageMap
from gcs_swarm.output.metrics import Track
from gcs_swarm.output.render import render
from gcs_swarm.output.tlog_reader import FlightAttitude

FloatArray = NDArray[np.float64]
GAP_COLOUR = "#e0201b"
AXES = ("x (east)", "y (north)", "z (up)")


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _outline(ax: Any, field_m: FloatArray, exclusions_m: Sequence[FloatArray]) -> None:
    ax.add_patch(PolygonPatch(field_m[:, :2], closed=True, fill=False, edgecolor="black", lw=1.2,
                              label="field"))
    for k, zone in enumerate(exclusions_m):
        ax.add_patch(PolygonPatch(np.asarray(zone)[:, :2], closed=True, fill=False, hatch="///",
                                  edgecolor="#555555", lw=0.8,
                                  label="exclusion" if k == 0 else None))


def plot_coverage_map(path: Path, cmap: CoverageMap, field_m: FloatArray,
                      exclusions_m: Sequence[FloatArray], title: str) -> Path:
    """Cells coloured by how many vehicles saw them; gaps red; exclusions hatched."""
    top = max(1, int(cmap.counts.max()))
    greens = plt.get_cmap("Greens")(np.linspace(0.35, 0.95, top))
    colours = ListedColormap(np.vstack([matplotlib.colors.to_rgba(GAP_COLOUR), greens]))
    norm = BoundaryNorm(np.arange(-0.5, top + 1.0), colours.N)
    shown = np.ma.masked_where(~cmap.in_field, cmap.counts)
    fig, ax = plt.subplots(figsize=(7, 6))
    im = ax.imshow(shown, origin="lower", extent=cmap.extent_m(), cmap=colours, norm=norm,
                   interpolation="nearest")
    bar = fig.colorbar(im, ax=ax, ticks=range(top + 1), shrink=0.8)
    bar.set_label("vehicles whose footprint saw the cell (0 = gap)")
    _outline(ax, field_m, exclusions_m)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{title}\ncovered {100 * cmap.covered_fraction:.2f} %, widest gap "
                 f"{cmap.widest_gap_m:.2f} m, cell {cmap.cell_m:.2f} m")
    if exclusions_m:
        ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def _per_vehicle(track: Track) -> list[tuple[int, FloatArray, FloatArray, FloatArray]]:
    """(system id, t_s, pos_m, vel_m_s) of each vehicle's live samples."""
    out = []
    for i, sys_id in enumerate(track.system_ids):
        live = track.alive[:, i]
        out.append((sys_id, track.t_s[live], track.pos_m[live, i], track.vel_m_s[live, i]))
    return out


def plot_positions(path: Path, track: Track, title: str) -> Path:
    """Figure 20: x, y, z of every vehicle vs mission time."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for sys_id, t_s, pos, _ in _per_vehicle(track):
        for k, ax in enumerate(axes):
            ax.plot(t_s, pos[:, k], lw=1, label=f"vehicle {sys_id}")
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"{AXES[k]} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    axes[0].set_title(title)
    axes[-1].set_xlabel("mission time (s)")
    return _save(fig, path)


def plot_paths_3d(path: Path, track: Track, field_m: FloatArray, title: str) -> Path:
    """Figures 21-22: 3D paths above the field outline (z = 0)."""
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    ring = np.vstack([field_m[:, :2], field_m[:1, :2]])
    ax.plot(ring[:, 0], ring[:, 1], np.zeros(len(ring)), color="black", lw=1, label="field")
    for sys_id, _, pos, _ in _per_vehicle(track):
        ax.plot(pos[:, 0], pos[:, 1], pos[:, 2], lw=1, label=f"vehicle {sys_id}")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_paths_2d(path: Path, track: Track, field_m: FloatArray,
                  exclusions_m: Sequence[FloatArray], title: str) -> Path:
    """Figure 23: top view of the paths over the field and exclusion zones."""
    fig, ax = plt.subplots(figsize=(7, 6))
    _outline(ax, field_m, exclusions_m)
    for sys_id, _, pos, _ in _per_vehicle(track):
        if len(pos):
            line = ax.plot(pos[:, 0], pos[:, 1], lw=1, label=f"vehicle {sys_id}")[0]
            ax.plot(*pos[0, :2], "o", color=line.get_color(), ms=4)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_speeds(path: Path, track: Track, title: str) -> Path:
    """Speed norm |v| of every vehicle vs mission time."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for sys_id, t_s, _, vel in _per_vehicle(track):
        ax.plot(t_s, np.linalg.norm(vel, axis=1), lw=1, label=f"vehicle {sys_id}")
    ax.set_xlabel("mission time (s)")
    ax.set_ylabel("|v| (m/s)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    return _save(fig, path)


def plot_attitude(path: Path, flight: FlightAttitude, title: str) -> Path:
    """Figure 24: roll, pitch, yaw (degrees) per vehicle vs vehicle time."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for sys_id, s in flight.attitude.items():
        for ax, angle in zip(axes, (s.roll_rad, s.pitch_rad, s.yaw_rad), strict=True):
            ax.plot(s.t_s, np.degrees(angle), lw=0.8, label=f"vehicle {sys_id}")
    for ax, name in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    axes[0].set_title(title)
    axes[-1].set_xlabel("vehicle time since boot (s)")
    return _save(fig, path)


def plot_thrust(path: Path, flight: FlightAttitude, title: str) -> Path:
    """Figure 25: normalised thrust (0..1) per vehicle vs vehicle time."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for sys_id, s in flight.thrust.items():
        ax.plot(s.t_s, s.thrust, lw=0.8, label=f"vehicle {sys_id} ({s.source})")
    ax.set_xlabel("vehicle time since boot (s)")
    ax.set_ylabel("normalised thrust")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def _fmt(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}: {_fmt(v)}" for k, v in value.items())
    if isinstance(value, list):
        return ", ".join(_fmt(v) for v in value) or "none"
    return str(value)


SUMMARY_KEYS = ("mission", "vehicles", "completed", "duration_s", "coverage_fraction",
                "widest_gap_m", "distance_flown_m", "min_separation_m", "max_speed_mps",
                "vehicles_lost", "final_cvt_error_m")


def render_html(summary: dict[str, Any], figures: Sequence[tuple[str, Path]],
                notes: Sequence[str]) -> str:
    """The report page: summary table, notes, then each (caption, png) embedded as a data URI."""
    rows = "\n".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(_fmt(summary[k]))}</td></tr>"
        for k in SUMMARY_KEYS if k in summary
    )
    parts = []
    for caption, png in figures:
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        parts.append(f'<figure><img alt="{html.escape(caption)}" '
                     f'src="data:image/png;base64,{data}">'
                     f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    note_html = "".join(f"<p class=note>{html.escape(n)}</p>" for n in notes)
    name = html.escape(str(summary.get("mission", "run")))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name}: coverage report</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 1em auto; color: #222; }}
table {{ border-collapse: collapse; }}
th, td {{ border: 1px solid #bbb; padding: 0.2em 0.6em; text-align: left; }}
figure {{ margin: 1.5em 0; }} img {{ max-width: 100%; }}
.note {{ color: #8a5a00; }}
</style></head><body>
<h1>{name}: coverage report</h1>
<table>
{rows}
</table>
{note_html}
{"".join(parts)}
</body></html>
"""


#: (caption, png path, draw): a figure of the report, drawn and saved by draw()
Figure = tuple[str, Path, Callable[[], Path]]


def report_figures(out_dir: Path, summary: dict[str, Any], track: Track, cmap: CoverageMap,
                   field_m: FloatArray, exclusions_m: Sequence[FloatArray],
                   flight: FlightAttitude | None) -> tuple[list[Figure], list[str]]:
    """The report's figures (not drawn yet) and its notes.

    ``flight`` None (a kinematic `simulate` run, no tlog): attitude and thrust are omitted and
    the report says so; likewise thrust alone when the flight used velocity setpoints.
    """
    name = str(summary.get("mission", "run"))
    field = np.asarray(field_m, dtype=float)

    def fig(caption: str, png: str, draw: Callable[[Path], Path]) -> Figure:
        path = out_dir / png
        return caption, path, lambda: draw(path)

    figures = [
        fig("Ground coverage map: cells coloured by the number of vehicles whose footprint saw "
            "them; gaps in red, exclusion zones hatched", "coverage_map.png",
            lambda p: plot_coverage_map(p, cmap, field, exclusions_m,
                                        f"{name}: ground coverage")),
        fig("Positions vs time (figure 20)", "positions.png",
            lambda p: plot_positions(p, track, f"{name}: positions")),
        fig("3D paths over the field (figures 21-22)", "paths_3d.png",
            lambda p: plot_paths_3d(p, track, field, f"{name}: 3D paths")),
        fig("Top view of the paths over the field (figure 23)", "paths_2d.png",
            lambda p: plot_paths_2d(p, track, field, exclusions_m, f"{name}: paths, top view")),
        fig("Speed norms vs time", "speeds.png",
            lambda p: plot_speeds(p, track, f"{name}: speed norms")),
    ]
    notes = []
    if flight is None or not flight.attitude:
        notes.append("No attitude or thrust figures: no flight.tlog with ATTITUDE messages was "
                     "given (a kinematic `simulate` run models positions only).")
    else:
        attitude = flight
        figures.append(fig("Roll, pitch, yaw vs time (figure 24), from flight.tlog ATTITUDE",
                           "attitude.png",
                           lambda p: plot_attitude(p, attitude, f"{name}: attitude")))
        if flight.thrust:
            figures.append(fig("Normalised thrust vs time (figure 25), from flight.tlog",
                               "thrust.png",
                               lambda p: plot_thrust(p, attitude, f"{name}: thrust")))
        else:
            notes.append("No thrust figure: flight.tlog has no ATTITUDE_TARGET or "
                         "SET_ATTITUDE_TARGET (the flight used position/velocity setpoints).")
    return figures, notes


def write_page(out_dir: Path, summary: dict[str, Any], figures: Sequence[Figure],
               notes: Sequence[str]) -> Path:
    """report.html from figures already drawn."""
    page = out_dir / "report.html"
    page.write_text(render_html(summary, [(c, png) for c, png, _ in figures], notes),
                    encoding="utf-8")
    return page


def write_report(out_dir: Path, summary: dict[str, Any], track: Track, cmap: CoverageMap,
                 field_m: FloatArray, exclusions_m: Sequence[FloatArray],
                 flight: FlightAttitude | None) -> list[Path]:
    """Write the figures (`report_figures`, on both cores: `render`) and report.html into
    out_dir; returns the files written."""
    figures, notes = report_figures(out_dir, summary, track, cmap, field_m, exclusions_m,
                                    flight)
    pngs = render([(png, draw) for _, png, draw in figures])
    return [*pngs, write_page(out_dir, summary, figures, notes)]
