"""plan.png: the survey plan drawn over the field in the mission frame (ENU metres)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon as PolygonPatch
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon

from gcs_swarm.survey.planner import SurveyPlan

FloatArray = NDArray[np.float64]


def _nice_length(span_m: float) -> float:
    """A round scale-bar length near a fifth of the span (1, 2 or 5 x 10^k m)."""
    raw = max(span_m / 5.0, 1e-3)
    exp = 10.0 ** np.floor(np.log10(raw))
    return float(min((m * exp for m in (1.0, 2.0, 5.0, 10.0)), key=lambda v: abs(v - raw)))


def draw_plan(plan: SurveyPlan, starts_m: FloatArray, path: Path, title: str) -> None:
    """Write the field, exclusions, obstacles, lanes, path, F(0) and start positions."""
    task = plan.task
    fig, ax = plt.subplots(figsize=(8, 8), dpi=120)
    ax.add_patch(PolygonPatch(np.asarray(task.field_m), closed=True, facecolor="#d8efc8",
                              edgecolor="#3a7d20", lw=1.5, label="field"))
    for k, zone in enumerate(task.exclusions_m):
        ax.add_patch(PolygonPatch(np.asarray(zone), closed=True, facecolor="#f4c7c3",
                                  edgecolor="#b3261e", hatch="//", lw=1.0,
                                  label="exclusion" if k == 0 else None))
    for k, obs in enumerate(task.obstacles):
        outline = np.asarray(obs.outline_m)
        shape = Point(outline[0]) if len(outline) < 3 else Polygon(outline)
        halo = np.asarray(shape.buffer(obs.inflate_m).exterior.coords)
        ax.add_patch(PolygonPatch(halo, closed=True, facecolor="none", edgecolor="#7b1fa2",
                                  ls="--", lw=1.0, label="obstacle keep-out" if k == 0 else None))
        ax.plot(outline[:, 0], outline[:, 1], "^", color="#7b1fa2", ms=7)
    ax.plot(plan.path_m[:, 0], plan.path_m[:, 1], color="#555", lw=0.8, ls=":", label="path")
    for k, lane in enumerate(plan.lanes):
        ax.annotate("", xy=lane[1], xytext=lane[0],
                    arrowprops={"arrowstyle": "->", "color": "#1565c0", "lw": 1.6})
        if k == 0:
            ax.plot([], [], color="#1565c0", lw=1.6, label=f"lanes ({plan.lane_count})")
    f0 = plan.region0.vertices_m[:, :2]
    ax.add_patch(PolygonPatch(f0, closed=True, facecolor="#ffb30055", edgecolor="#e65100",
                              lw=1.5, label="F(0)"))
    starts = np.atleast_2d(starts_m)
    ax.plot(starts[:, 0], starts[:, 1], "o", color="k", ms=5, label="start positions")
    pts = np.vstack([np.asarray(task.field_m), f0, starts[:, :2], plan.path_m[:, :2]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * float(max(hi - lo)) + 1.0
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    span = float(max(hi - lo))
    bar = _nice_length(span)
    ax.add_artist(AnchoredSizeBar(ax.transData, bar, f"{bar:g} m", "lower right",
                                  pad=0.5, frameon=True, size_vertical=span / 200))
    ax.annotate("N", xy=(0.06, 0.95), xytext=(0.06, 0.84), xycoords="axes fraction",
                ha="center", va="center", fontsize=12, fontweight="bold",
                arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.5})
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{title}: {plan.lane_count} lanes, heading {plan.heading_deg:.0f}°, "
                 f"swath {plan.swath_width_m:.1f} m")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
