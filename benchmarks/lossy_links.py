"""The crop field (and case 5) flown by `fly` over the built-in simulator's faulty links.

    python3 benchmarks/lossy_links.py

Each row is one `fly --speed max` run in lockstep (the faults are drawn in simulation time from
the mission's seed: a row is the same on any machine and load) with the mission's ``world:
links:`` rule of that row; it prints what summary.json says: completed, mission time to done,
coverage, minimum separation after take-off, vehicles dropped, and the loss the coordinator
measured from sequence numbers (mean over the vehicles).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_fly_max import free_sim_ports  # noqa: E402

from gcs_swarm.fly import run_fly  # noqa: E402

CASES = [
    ("sitl-crop-field.yaml", "lossless", ""),
    ("sitl-crop-field.yaml", "30 % loss both ways", "    - {loss: 0.3}\n"),
    ("sitl-crop-field.yaml", "bursty 10 % (gemodel p 2.78 %, r 25 %), 150 +- 50 ms, "
     "5 % reorder, 5 % duplicate",
     "    - {gemodel: {p: 0.0278, r: 0.25}, delay: 0.15, jitter: 0.05, reorder: 0.05, "
     "duplicate: 0.05}\n"),
    ("sitl-crop-field.yaml", "vehicle 2 black-holed 60-65 s",
     "    - {vehicle: 2, blackholes: [[60, 65]]}\n"),
    ("case5-failures.yaml", "lossless", ""),
    ("case5-failures.yaml", "30 % loss both ways", "    - {loss: 0.3}\n"),
]


def fly_once(mission_name: str, links: str, tmp: Path) -> dict:
    text = (ROOT / "missions/paper" / mission_name).read_text()
    mission = tmp / mission_name
    mission.write_text(text + (f"\nworld:\n  links:\n{links}" if links else ""))
    out = tmp / "out"
    n = 9 if "case5" in mission_name else 3
    args = argparse.Namespace(mission=str(mission), out=str(out), speed="max", quiet=True,
                              connect=None, signing_key=None,
                              sim_ports=free_sim_ports(n))
    run_fly(args)
    return json.loads((out / "summary.json").read_text())


def main() -> None:
    print("| mission | links | completed | done at (mission s) | coverage | min separation (m) "
          "| dropped | measured loss |")
    print("|---|---|---|---|---|---|---|---|")
    for mission_name, label, links in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            s = fly_once(mission_name, links, Path(tmp))
        done = next((e.split()[0] for e in s["events"] if e.endswith("phase done")), "-")
        loss = [c["loss_fraction"] for c in s["links"]["vehicles"].values()]
        print(f"| {mission_name} | {label} | {s['completed']} | {done} | "
              f"{s['coverage_fraction']:.4f} | {s['min_separation_flight_m']:.2f} | "
              f"{s['vehicles_dropped']} | {sum(loss) / len(loss):.3f} |")


if __name__ == "__main__":
    main()
