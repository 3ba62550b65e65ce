"""Figures a user would rather look at than read (the paper's figures 2-10), as PNG files.

Uses matplotlib's non-interactive Agg backend, so it works with no screen.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import shapely
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from numpy.typing import NDArray

from gcs_swarm.coverage.sweep import SweepMotion, piece_extent, piece_section, uv_to_world
from gcs_swarm.geometry.clip import exact_cells
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.domain import Box, SweepTask
from gcs_swarm.output.metrics import Track

FloatArray = NDArray[np.float64]
REGION_COLOUR = "#f5d327"


def _add_region(ax: Axes3D, region: PlanarRegion, alpha: float = 0.35) -> None:
    poly = Poly3DCollection([region.vertices_m], alpha=alpha, facecolor=REGION_COLOUR,
                            edgecolor="#b08d00")
    ax.add_collection3d(poly)


def _add_sweep_volume(ax: Axes3D, task: SweepTask) -> None:
    """Draw the swept volume S as translucent prisms (the paper's yellow volume)."""
    for piece in task.volume:
        lo, hi = piece_extent(piece, task.axis)
        outline = np.asarray(piece_section(piece, task.axis).exterior.coords)[:-1]
        a, b = uv_to_world(outline, task.axis, lo), uv_to_world(outline, task.axis, hi)
        faces = [a, b] + [
            np.array([a[k], a[(k + 1) % len(a)], b[(k + 1) % len(b)], b[k]]) for k in range(len(a))
        ]
        ax.add_collection3d(
            Poly3DCollection(faces, alpha=0.12 if isinstance(piece, Box) else 0.15,
                             facecolor=REGION_COLOUR, edgecolor="#c9a800", linewidths=0.3)
        )


def _equal_axes(ax: Axes3D, pts: FloatArray) -> None:
    """Same scale on all three axes, each spanning only the data (plus a margin)."""
    lo, hi = pts.min(axis=0) - 0.5, pts.max(axis=0) + 0.5
    # keep flat scenes (a field flown at 2 m) readable: z spans at least a quarter of x/y
    min_z_span = 0.25 * float(max(hi[0] - lo[0], hi[1] - lo[1]))
    if hi[2] - lo[2] < min_z_span:
        lo[2] = max(0.0, lo[2]) if hi[2] - min_z_span < 0 else hi[2] - min_z_span
        hi[2] = lo[2] + min_z_span
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect((float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(hi[2] - lo[2])))


def plot_trajectories_3d(path: Path, track: Track, regions: Sequence[PlanarRegion],
                         title: str, sweep: SweepMotion | None = None) -> Path:
    """3D trajectories, the region(s) and final positions (figures 2, 4, 6, 8, 11)."""
    fig = plt.figure(figsize=(9, 7))
    ax = cast(Axes3D, fig.add_subplot(projection="3d"))
    if sweep is not None:
        _add_sweep_volume(ax, sweep.task)
    for region in regions:
        _add_region(ax, region)
    n = track.pos_m.shape[1]
    colours = plt.cm.tab20(np.linspace(0, 1, max(n, 2)))
    for i in range(n):
        seen = track.alive[:, i]
        p = track.pos_m[seen, i]
        if len(p) == 0:
            continue
        lost = not track.alive[-1, i]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=0.9, color=colours[i % len(colours)],
                ls=":" if lost else "-")
        ax.scatter(*p[-1], s=18, color="k" if lost else colours[i % len(colours)],
                   marker="x" if lost else "o")
        ax.scatter(*p[0], s=6, color="grey")
    pts = track.live_points()
    extra = [r.vertices_m for r in regions]
    _equal_axes(ax, np.concatenate([pts, *extra]) if extra else pts)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.set_title(title)
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _finish_time_plot(fig: plt.Figure, ax: plt.Axes, path: Path, ylabel: str, title: str) -> Path:
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_control_norms(path: Path, track: Track, title: str, bound_m_s: float | None) -> Path:
    """|u_i(t)| for every vehicle (figures 3, 5, 7, 9); for a flight's track, the measured
    speed |v_i(t)|, labelled so."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    speeds = np.linalg.norm(track.vel_m_s, axis=2)
    speeds[~track.alive] = np.nan
    ax.plot(track.t_s, speeds, lw=0.8)
    if bound_m_s is not None:
        ax.axhline(bound_m_s, color="k", ls="--", lw=0.8, label=f"bound {bound_m_s:.2f} m/s")
        ax.legend(loc="upper right")
    label = "|u_i| (m/s)" if track.vel_source == "command" else "measured speed |v_i| (m/s)"
    return _finish_time_plot(fig, ax, path, label, title)


def plot_cost(path: Path, t_s: FloatArray, cost: FloatArray, title: str) -> Path:
    """The locational cost H (eq. 8) over time."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(t_s, cost, lw=1.0)
    return _finish_time_plot(fig, ax, path, "H (m^4)", title)


def plot_cells(path: Path,
               snapshots: Sequence[tuple[float, PlanarRegion, FloatArray, FloatArray]]) -> Path:
    """Voronoi cells over F(t) at chosen instants, in the region's own frame (figure 10).

    Each snapshot is (t, region, projected generators (N, 2), centroids (N, 2)), all in {B}.
    """
    k = max(len(snapshots), 1)
    cols = min(k, 3)
    rows = (k + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), squeeze=False)
    for ax, (t, region, gens, cents) in zip(axes.ravel(), snapshots, strict=False):
        outline = np.vstack([region.polygon_b, region.polygon_b[:1]])
        ax.fill(outline[:, 0], outline[:, 1], color=REGION_COLOUR, alpha=0.35)
        # the clipped rings of non-convex regions may carry bridges: draw exact cells
        for cell in exact_cells(region.polygon_b, gens):
            for part in shapely.get_parts(cell):
                if part.geom_type == "Polygon":
                    c = np.asarray(part.exterior.coords)
                    ax.plot(c[:, 0], c[:, 1], color="#555555", lw=0.7)
        ax.scatter(gens[:, 0], gens[:, 1], s=10, color="tab:blue", label="vehicles")
        ax.scatter(cents[:, 0], cents[:, 1], s=14, marker="+", color="tab:red", label="centroids")
        ax.set_aspect("equal")
        ax.set_xlabel("x̄ in F(t) (m)")
        ax.set_ylabel("ȳ in F(t) (m)")
        ax.set_title(f"t = {t:.1f} s")
    for ax in axes.ravel()[len(snapshots):]:
        ax.axis("off")
    axes.ravel()[0].legend(loc="upper right", fontsize=7)
    return _save(fig, path)
