"""Benchmark: `load_mission` (the checks `gcs-swarm check` runs) and the survey plan (what
`gcs-swarm plan` computes) against the field's vertex count and area (issue 16).

Fields: a non-convex three-lobed outline r(t) = R (1 + 0.25 sin 3t + 0.1 cos(5t + 1)),
sampled at n evenly spaced angles with 3 cm of radial jitter (a surveyed boundary), scaled to
the requested area; 3 vehicles, 20 m footprint, 20 % side overlap (a 48 m swath), heading auto,
local frame. Each case runs in a fresh process (peak RSS is per process, from getrusage),
with a 4 GB address-space limit and a timeout, so a case that blows up does not take the
machine with it. Prints a markdown table: load+check time, plan time, the whole process's
peak RSS and what the case added over the imports.

    python3 benchmarks/bench_planner.py [--vertices 100 1000 5000 20000] [--areas 1 10 100 500]
    python3 benchmarks/bench_planner.py --irregular   # the example's plan and re-plan times
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LIMIT_BYTES = 4 * 1024**3
_GAP_WORDS = {True: "yes", False: "no", None: "n/a"}  # n/a: a planner without the check
TIMEOUT_S = 300.0

MISSION = """\
name: bench-{n}-{ha}ha
frame: local
duration: 86400
vehicles:
  count: 3
  initial_positions: [[{x0}, {y0}, 0], [{x1}, {y0}, 0], [{x2}, {y0}, 0]]
  max_speed: 12.0
  sensing_range: 5.0
  comm_range: 200.0
  endurance: 86400
control:
  law: repulsive
  gains: [8.0, 8.0, 8.0]
  repulsion: {{gains: [1, 1, 1], distance: 0.5}}
task:
  survey:
    field: {field}
    altitude: 40
    camera: {{footprint: 20.0}}
    side_overlap: 0.2
    heading: auto
    speed: 4.0
    max_accel: 1.0
end_action: land
"""


def field_outline(n_vertices: int, area_ha: float, seed: int = 0) -> np.ndarray:
    """(n, 2) ENU metres: the benchmark's three-lobed outline of ``area_ha`` hectares."""
    t = np.linspace(0.0, 2.0 * np.pi, n_vertices, endpoint=False)
    r = 1.0 + 0.25 * np.sin(3.0 * t) + 0.1 * np.cos(5.0 * t + 1.0)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)])
    x, y = pts[:, 0], pts[:, 1]
    unit_area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
    pts *= np.sqrt(area_ha * 1e4 / unit_area)
    jitter = np.random.default_rng(seed).uniform(-0.03, 0.03, n_vertices)
    pts += pts / np.linalg.norm(pts, axis=1, keepdims=True) * jitter[:, None]
    return pts


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def run_case(n_vertices: int, area_ha: float) -> dict:
    """In this process: write the mission, load (check) it and plan it; times and memory."""
    from gcs_swarm.mission.loader import load_mission
    from gcs_swarm.survey.mission_plan import plan_for_mission

    base_mb = _rss_mb()
    pts = field_outline(n_vertices, area_ha)
    y0 = float(pts[:, 1].min()) - 10.0
    text = MISSION.format(n=n_vertices, ha=area_ha, field=json.dumps(np.round(pts, 3).tolist()),
                          x0=-5.0, x1=0.0, x2=5.0, y0=y0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.yaml"
        path.write_text(text)
        t0 = time.perf_counter()
        mission = load_mission(str(path))
        t1 = time.perf_counter()
        plan = plan_for_mission(mission)
        t2 = time.perf_counter()
    return {"vertices": n_vertices, "area_ha": area_ha, "load_s": t1 - t0, "plan_s": t2 - t1,
            "peak_rss_mb": _rss_mb(), "added_mb": _rss_mb() - base_mb,
            "lanes": plan.lane_count, "gap_free": getattr(plan, "gap_free", None),
            "heading_deg": plan.heading_deg, "duration_s": plan.duration_s}


def run_irregular() -> dict:
    """Plan and re-plan (vehicle 2 lost at 150 s) times of the irregular-field example."""
    from gcs_swarm.mission.loader import load_mission
    from gcs_swarm.survey.mission_plan import plan_for_mission
    from gcs_swarm.survey.planner import replan_remaining

    mission = load_mission(str(ROOT / "missions" / "examples" / "irregular-field.yaml"))
    t0 = time.perf_counter()
    plan = plan_for_mission(mission)
    t1 = time.perf_counter()
    replan_remaining(plan, 150.0, 2)
    t2 = time.perf_counter()
    return {"plan_s": t1 - t0, "replan_s": t2 - t1, "peak_rss_mb": _rss_mb()}


def _child(args: list[str]) -> dict | str:
    """Run one case in a fresh process under the memory limit; its result, or why not."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))

    try:
        done = subprocess.run([sys.executable, __file__, *args], capture_output=True,
                              text=True, timeout=TIMEOUT_S, preexec_fn=limit,
                              env={**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH",
                                                                            str(ROOT))})
    except subprocess.TimeoutExpired:
        return f"> {TIMEOUT_S:.0f} s"
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["?"]
        return "out of memory (> 4 GB)" if "MemoryError" in done.stderr else tail[0][:60]
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, nargs="*",
                        default=[100, 1000, 2000, 5000, 10000, 20000])
    parser.add_argument("--areas", type=float, nargs="*", default=[1, 10, 100, 500])
    parser.add_argument("--area-vertices", type=int, default=1000)
    parser.add_argument("--irregular", action="store_true")
    parser.add_argument("--one", nargs=2, metavar=("VERTICES", "AREA_HA"))
    parser.add_argument("--one-irregular", action="store_true")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_case(int(args.one[0]), float(args.one[1]))))
        return
    if args.one_irregular:
        print(json.dumps(run_irregular()))
        return
    if args.irregular:
        print(_child(["--one-irregular"]))
        return
    print("| vertices | area | load + check | plan | peak RSS | added | lanes | gap-free |")
    print("|---:|---:|---:|---:|---:|---:|---:|:---:|")
    cases = [(n, 10.0) for n in args.vertices]
    cases += [(args.area_vertices, a) for a in args.areas if a != 10.0]
    for n, area in cases:
        got = _child(["--one", str(n), str(area)])
        if isinstance(got, str):
            print(f"| {n} | {area:g} ha | {got} | | | | | |", flush=True)
            continue
        print(f"| {n} | {area:g} ha | {got['load_s']:.2f} s | {got['plan_s']:.2f} s | "
              f"{got['peak_rss_mb']:.0f} MB | {got['added_mb']:.0f} MB | {got['lanes']} | "
              f"{_GAP_WORDS[got['gap_free']]} |", flush=True)


if __name__ == "__main__":
    main()
