"""The paper's crop field (missions/paper/sitl-crop-field.yaml) flown with `gcs-swarm fly
--connect` against 3 PX4 SITL instances 5 m apart, and its ground coverage from trajectory.csv.

    python3 tests/px4/crop_field.py --form velocity|position|attitude --out DIR

runs one flight in a private namespace (root) with $GCS_SWARM_PX4_SITL and prints the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from gcs_swarm.coverage.coverage import covered_mask, ground_samples

ROOT = Path(__file__).parents[2]
MISSION = ROOT / "missions" / "paper" / "sitl-crop-field.yaml"
FORMS = ("velocity", "position", "attitude")
FIELD_M = [(0.0, 0.0), (32.0, 0.0), (32.0, 40.0), (0.0, 40.0)]
#: the issue's coverage figure: a 3.0 m square (north-up) camera footprint
FOOTPRINT_M = 3.0
SPACING_M = 5.0  # PX4 instances spawn 5 m apart along east (start.sh SPACING_M)


def mission_text(form: str) -> str:
    """The crop-field mission flying ``form`` setpoints."""
    text = MISSION.read_text()
    assert "setpoint: velocity" in text
    return text.replace("setpoint: velocity", f"setpoint: {form}")


def write_mission(folder: Path, form: str) -> Path:
    path = folder / f"crop-field-{form}.yaml"
    path.write_text(mission_text(form))
    return path


def task_window_s(events: list[str]) -> tuple[float, float]:
    """Mission times (s) of the `phase run` and `phase end` events."""
    start = next(float(e.split()[0]) for e in events if e.endswith("phase run"))
    end = next(float(e.split()[0]) for e in events if e.endswith("phase end"))
    return start, end


def task_coverage(out: Path, footprint_m: float = FOOTPRINT_M) -> float:
    """Fraction of the field (0.25 m grid, as summary.json's coverage) seen by a
    ``footprint_m`` square north-up footprint under some trajectory.csv position (fly logs
    the task phase, t = task time)."""
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    targets = ground_samples(np.asarray(FIELD_M), 0.25)
    return float(covered_mask(targets, data[:, 2:4], footprint_m / 2, p=np.inf).mean())


def main() -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from sitl import Netns, fly_argv, px4_urls, sitl_dir_from_env

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--form", choices=FORMS, default="velocity")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    sitl = sitl_dir_from_env()
    if sitl is None:
        print("set GCS_SWARM_PX4_SITL", file=sys.stderr)
        return 2
    a.out.mkdir(parents=True, exist_ok=True)
    t = time.monotonic()
    with Netns(a.out) as ns:
        ns.start_px4(sitl, 3, spacing_m=SPACING_M)
        fly = ns.popen(fly_argv(write_mission(a.out, a.form), a.out / "out", px4_urls(3),
                                "--quiet"))
        _, err = fly.communicate(timeout=900)
    if not (a.out / "out" / "summary.json").exists():
        print(err, file=sys.stderr)
        return 1
    summary = json.loads((a.out / "out" / "summary.json").read_text())
    print(json.dumps({
        "form": a.form, "exit": fly.returncode, "completed": summary["completed"],
        "coverage_3m": task_coverage(a.out / "out"),
        "coverage_4m": task_coverage(a.out / "out", 4.0),
        "coverage_fraction_summary": summary["coverage_fraction"],
        "min_separation_m": summary["min_separation_m"],
        "max_speed_mps": summary["max_speed_mps"], "wall_s": time.monotonic() - t,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
