"""Benchmark the whole `gcs-swarm fly MISSION --speed max` command, as a user runs it.

    python3 benchmarks/bench_fly_max.py [--mission missions/paper/sitl-crop-field.yaml]
                                        [--runs 3] [--keep DIR] [--tree DIR ...]

Each run is a fresh process (``sys.executable -m gcs_swarm.cli fly MISSION --speed max --out
DIR --quiet --sim-ports API,REMOTE``, the built-in simulator in lockstep on free ports, so a
test running beside it cannot collide) into its own output directory. ``--tree`` runs the
code of other source trees too (e.g. a checkout of main), alternating run by run, so a
before/after comparison sees the same machine load. Per run:

- whole: wall seconds of the command, start to exit;
- start-up: from the start to fly.log's first line (imports, mission load, the partition
  kernels) plus the simulator's start (fly.log's "built-in simulator running" line);
- flight: from "built-in simulator running" to "built-in simulator stopped" (fly.log);
- outputs: from "built-in simulator stopped" to the exit (summary, trajectory, plots, report);
- CPU: user + system seconds of the command and its children (the simulator), getrusage;
- wall_time_s: summary.json's own figure (simulator start to the last tick).

Prints each run and the medians as a markdown table. The runs must complete (exit 0): a
failed run is reported and the script exits 1.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def free_sim_ports(count: int) -> tuple[int, int]:
    """(api, remote) port bases with ``count`` free UDP ports each, as `fly --sim-ports`."""
    for base in range(30000, 60000, 100):
        socks = []
        try:
            for port in [*range(base, base + count), *range(base + 50, base + 50 + count)]:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return base, base + 50
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free UDP ports")


def _log_times(log: Path) -> dict[str, float]:
    """Epoch seconds of fly.log's first line, the simulator's start and its stop."""
    marks: dict[str, float] = {}
    for line in log.read_text().splitlines():
        try:
            stamp = dt.datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
        except ValueError:
            continue
        marks.setdefault("first", stamp)
        if "built-in simulator running" in line:
            marks["sim_running"] = stamp
        elif "built-in simulator stopped" in line:
            marks["sim_stopped"] = stamp
    return marks


def run_once(mission: str, out: Path, tree: Path) -> dict[str, float]:
    """One command with the code of ``tree``, timed; KeyError/RuntimeError if it did not
    complete."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(tree))
    api, remote = free_sim_ports(10)
    cmd = [sys.executable, "-m", "gcs_swarm.cli", "fly", str(Path(mission).resolve()),
           "--speed", "max", "--out", str(out), "--quiet", "--sim-ports", f"{api},{remote}"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start_epoch, start = time.time(), time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=False)
    whole_s = time.perf_counter() - start
    end_epoch = start_epoch + whole_s
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"exit {proc.returncode}: {proc.stderr.strip()[-500:]}")
    marks = _log_times(out / "fly.log")
    summary = json.loads((out / "summary.json").read_text())
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {
        "whole_s": whole_s,
        "startup_s": marks["sim_running"] - start_epoch,
        "flight_s": marks["sim_stopped"] - marks["sim_running"],
        "outputs_s": end_epoch - marks["sim_stopped"],
        "cpu_s": cpu_s,
        "wall_time_s": float(summary["wall_time_s"]),
        "coverage": float(summary["coverage_fraction"]),
    }


COLUMNS = ["whole_s", "startup_s", "flight_s", "outputs_s", "cpu_s", "wall_time_s"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mission", default="missions/paper/sitl-crop-field.yaml")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--keep", default=None, help="write the runs' outputs under this directory")
    ap.add_argument("--tree", action="append", default=None, type=Path,
                    help="source tree to run (repeat to compare; default: this one)")
    args = ap.parse_args()
    trees = [t.resolve() for t in args.tree] if args.tree else [ROOT]
    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-fly-max-"))
    rows: dict[Path, list[dict[str, float]]] = {t: [] for t in trees}
    print(f"# {args.mission}, --speed max, {args.runs} runs per tree, load average "
          f"{os.getloadavg()[0]:.2f} at the start", flush=True)
    for k in range(args.runs):
        for j, tree in enumerate(trees):
            try:
                row = run_once(args.mission, base / f"tree{j}-run{k}", tree)
            except (RuntimeError, KeyError, OSError) as exc:
                print(f"{tree} run {k}: failed: {exc}", file=sys.stderr)
                return 1
            rows[tree].append(row)
            print(f"# {tree} run {k}: " + ", ".join(f"{c} {row[c]:.2f}" for c in COLUMNS)
                  + f", coverage {row['coverage']:.3f}, load {os.getloadavg()[0]:.2f}",
                  flush=True)
    for tree, runs in rows.items():
        print(f"\n{tree}\n\n| run | " + " | ".join(COLUMNS) + " |")
        print("|---" * (len(COLUMNS) + 1) + "|")
        for k, row in enumerate(runs):
            print(f"| {k} | " + " | ".join(f"{row[c]:.2f}" for c in COLUMNS) + " |")
        print("| median | " + " | ".join(
            f"{statistics.median(r[c] for r in runs):.2f}" for c in COLUMNS) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
