"""Fidelity of the stand-in against real PX4 SITL: the same scripted sequences on both, side by
side with the ratio stand-in / PX4. Prints a markdown table (and --json FILE keeps the runs).

    GCS_SWARM_PX4_SITL=../shared/px4-sitl python3 benchmarks/fidelity.py [--runs 2]

Sequences (tests/px4/sequences.py and tests/px4/mavsdk_flight.py): the calibration flight
(heading at spawn, OFFBOARD while disarmed with no stream, take-off in OFFBOARD to 2.7 m,
EKF noise in a 15 s hover at 6 m, offboard loss at 1 m/s, land and auto-disarm) and the MAVSDK
flight (take-off, 5 m north + 3 m up, land). PX4 runs in a private network namespace (root);
the stand-in's calibration flight runs in an explicitly stepped world (simulation time), its
MAVSDK flight against `sim-bridge --speed 1` in a namespace. Times are vehicle seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "px4"))

import sequences  # noqa: E402
from sitl import Netns, sim_bridge_argv, sitl_dir_from_env, wait_ready_lines  # noqa: E402

#: (key, label, unit) of the table rows
ROWS = [
    ("spawn_heading_deg", "heading at spawn, east of north", "deg"),
    ("offboard_disarmed_no_stream_result", "OFFBOARD disarmed, no stream: MAV_RESULT", ""),
    ("takeoff_to_2p7_s", "take-off in OFFBOARD: arm -> 2.7 m", "s"),
    ("takeoff_max_climb_mps", "take-off: max climb rate", "m/s"),
    ("takeoff_max_alt_m", "take-off to 3 m: max altitude", "m"),
    ("hover_alt_dev_max_m", "hover: altitude deviation max", "m"),
    ("hover_alt_rms_m", "hover: altitude rms", "m"),
    ("hover_horiz_dev_max_m", "hover: horizontal wander max", "m"),
    ("hover_rel_minus_local_m", "hover: relative_alt - (-z)", "m"),
    ("loss_leave_offboard_s", "offboard loss: leaves OFFBOARD after", "s"),
    ("loss_mode", "offboard loss: mode", ""),
    ("loss_drift_m", "offboard loss at 1 m/s: drift", "m"),
    ("loss_climb_m", "offboard loss: climb", "m"),
    ("loss_sink_mps", "offboard loss: sink rate (+ down)", "m/s"),
    ("resume_back_to_offboard_s", "setpoints resume: back in OFFBOARD after", "s"),
    ("land_cmd_to_touchdown_s", "LAND from 6 m: command -> touchdown", "s"),
    ("touchdown_to_disarm_s", "LAND: touchdown -> disarm", "s"),
    ("land_cmd_to_disarm_s", "LAND: command -> disarm", "s"),
    ("mavsdk_takeoff_done_s", "MAVSDK: arm+takeoff -> Hold at 2.5 m", "s"),
    ("mavsdk_arrive_s", "MAVSDK: 5 m north + 3 m up", "s"),
    ("mavsdk_land_to_disarm_s", "MAVSDK: land -> disarm", "s"),
    ("mavsdk_touchdown_to_disarm_s", "MAVSDK: touchdown -> disarm", "s"),
]


def _derive(r: dict[str, Any]) -> dict[str, Any]:
    r = dict(r)
    if "hover_rel_alt_m" in r:
        r["hover_rel_minus_local_m"] = r["hover_rel_alt_m"] - r["hover_minus_z_m"]
    if "spawn_heading_deg" in r:  # signed: degrees east of north
        r["spawn_heading_deg"] = (r["spawn_heading_deg"] + 180.0) % 360.0 - 180.0
    return r


def px4_calibration(sitl: Path, work: Path) -> dict[str, Any]:
    with Netns(work) as ns:
        ns.start_px4(sitl, 1)
        proc = ns.python("-c", "import json, sequences as s; l = s.UdpLink(14540); "
                         "print(json.dumps(s.calibration_flight(s.Pilot(l))))",
                         cwd=ROOT / "tests" / "px4")
        out, err = proc.communicate(timeout=400)
        if proc.returncode != 0:
            raise RuntimeError(err[-3000:])
        return _derive(json.loads(out))


def stand_in_calibration(seed: int) -> dict[str, Any]:
    return _derive(sequences.calibration_flight(sequences.Pilot(sequences.WorldLink(seed=seed))))


def mavsdk(work: Path, sitl: Path | None) -> dict[str, Any]:
    """The MAVSDK flight on PX4 (``sitl``) or on `sim-bridge --speed 1` (None)."""
    with Netns(work) as ns:
        if sitl is not None:
            ns.start_px4(sitl, 1)
        else:
            wait_ready_lines(ns.popen(sim_bridge_argv(1)), 1)
        proc = ns.python("tests/px4/mavsdk_flight.py")
        out, err = proc.communicate(timeout=400)
        if proc.returncode != 0:
            raise RuntimeError(err[-3000:])
    r = json.loads(out)
    return {"mavsdk_takeoff_done_s": r["takeoff_done_s"] - r["armed"][1][0],
            "mavsdk_arrive_s": r["arrive_s"], "mavsdk_land_to_disarm_s": r["land_to_disarm_s"],
            "mavsdk_touchdown_to_disarm_s": r["touchdown_to_disarm_s"]}


def _fmt(values: list[Any]) -> str:
    if not values:
        return "-"
    if all(isinstance(v, (int, float)) and v is not None for v in values):
        lo, hi = min(values), max(values)
        return f"{lo:.2f}" if math.isclose(lo, hi, abs_tol=0.005) else f"{lo:.2f} .. {hi:.2f}"
    return "/".join(sorted({str(v) for v in values}))


def _ratio(a: list[Any], b: list[Any]) -> str:
    """Mean stand-in / mean PX4 (``-`` where PX4's mean is within 0.05 of zero)."""
    nums = [v for v in a + b if isinstance(v, (int, float)) and v is not None]
    if len(nums) != len(a) + len(b) or not a or not b:
        return "same" if a and b and {str(v) for v in a} == {str(v) for v in b} else "differs"
    mean_a, mean_b = sum(a) / len(a), sum(b) / len(b)
    return f"{mean_b / mean_a:.2f}" if abs(mean_a) > 0.05 else "-"


def table(px4: list[dict[str, Any]], stand_in: list[dict[str, Any]]) -> str:
    lines = ["| behaviour | PX4 v1.16 SIH | stand-in | stand-in / PX4 |", "|---|---|---|---|"]
    for key, label, unit in ROWS:
        a = [r[key] for r in px4 if key in r]
        b = [r[key] for r in stand_in if key in r]
        name = f"{label} ({unit})" if unit else label
        ratio = "-" if unit == "deg" else _ratio(a, b)  # a heading ratio means nothing
        lines.append(f"| {name} | {_fmt(a)} | {_fmt(b)} | {ratio} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2, help="runs of each sequence on each side")
    ap.add_argument("--json", type=Path, help="also write every run here")
    ap.add_argument("--stand-in-only", action="store_true")
    ap.add_argument("--from-json", type=Path, help="print the table of runs saved by --json")
    a = ap.parse_args()
    if a.from_json is not None:
        saved = json.loads(a.from_json.read_text())
        print(table([_derive(r) for r in saved["px4"]], [_derive(r) for r in saved["stand_in"]]))
        return 0
    sitl = sitl_dir_from_env()
    if sitl is None and not a.stand_in_only:
        print("set GCS_SWARM_PX4_SITL to a PX4 SITL folder (or --stand-in-only)", file=sys.stderr)
        return 2
    px4: list[dict[str, Any]] = []
    stand_in: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="fidelity-") as tmp:
        for k in range(a.runs):
            s = stand_in_calibration(seed=k)
            s.update(mavsdk(Path(tmp) / f"sm{k}", None))
            stand_in.append(s)
            if sitl is not None and not a.stand_in_only:
                p = px4_calibration(sitl, Path(tmp) / f"pc{k}")
                p.update(mavsdk(Path(tmp) / f"pm{k}", sitl))
                px4.append(p)
            print(f"run {k + 1}/{a.runs} done", file=sys.stderr)
    if a.json is not None:
        a.json.write_text(json.dumps({"px4": px4, "stand_in": stand_in}, indent=1))
    print(table(px4, stand_in))
    return 0


if __name__ == "__main__":
    sys.exit(main())
