"""Physics-only real-time factor: flight dynamics + FlightController at the physics rate.

Half the vehicles hover, half fly a moving position target (1 m/s with velocity feed-forward,
every fourth one with the sliding-mode law). Reports the median over repeats of
simulated seconds per wall second, as a markdown table.

    python3 benchmarks/bench_physics.py [--counts 1 10 100 1000] [--jsbsim-counts 1 10]
                                        [--sim-seconds 2] [--repeats 5] [--rate-hz 250]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sim_bridge.flight.control import FlightController
from sim_bridge.flight.fleet import FdmKind, make_fleet
from sim_bridge.flight.types import ControlTarget


def run_once(kind: FdmKind, n: int, sim_s: float, rate_hz: float, integrator: str) -> float:
    """Real-time factor of one run of n vehicles for sim_s simulated seconds."""
    side = int(np.ceil(np.sqrt(n)))
    spawn = np.array([[5.0 * (i % side), 5.0 * (i // side), 2.0] for i in range(n)])
    if kind == "rigid":
        from sim_bridge.flight.rigid_body import RigidBodyFleet

        fleet = RigidBodyFleet(spawn, physics_rate_hz=rate_hz, integrator=integrator)  # type: ignore[arg-type]
    else:
        fleet = make_fleet(kind, spawn, physics_rate_hz=rate_hz)
    ctrl = FlightController(fleet.params, n)
    target = ControlTarget(n)
    target.motors_on[:] = True
    target.pos_enu_m[:] = spawn
    target.yaw_enu_rad[:] = 0.0
    moving = np.arange(n) % 2 == 1
    target.use_sliding_mode[:] = np.arange(n) % 4 == 3
    vel = np.array([1.0, 0.0, 0.0])
    target.vel_enu_m_s[moving] = vel
    dt = 1.0 / rate_hz
    steps = round(sim_s * rate_hz)
    t0 = time.perf_counter()
    for k in range(steps):
        target.pos_enu_m[moving] = spawn[moving] + vel * (k * dt)
        fleet.step(ctrl.compute(fleet.state, target, dt), dt)
    return sim_s / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 10, 100, 1000])
    ap.add_argument("--jsbsim-counts", type=int, nargs="*", default=[1, 10])
    ap.add_argument("--sim-seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rate-hz", type=float, default=250.0)
    ap.add_argument("--integrators", nargs="+", default=["semi_implicit", "rk4"])
    args = ap.parse_args()

    rows = []
    for integrator in args.integrators:
        for n in args.counts:
            sim_s = args.sim_seconds if n < 1000 else args.sim_seconds / 2
            rtf = [
                run_once("rigid", n, sim_s, args.rate_hz, integrator)
                for _ in range(args.repeats)
            ]
            rows.append((f"rigid ({integrator})", n, statistics.median(rtf), min(rtf), max(rtf)))
            print(f"# rigid {integrator} N={n}: median {rows[-1][2]:.2f}x", flush=True)
    for n in args.jsbsim_counts:
        rtf = [
            run_once("jsbsim", n, args.sim_seconds, args.rate_hz, "")
            for _ in range(args.repeats)
        ]
        rows.append(("jsbsim F450", n, statistics.median(rtf), min(rtf), max(rtf)))
        print(f"# jsbsim N={n}: median {rows[-1][2]:.2f}x", flush=True)

    print(f"\nPhysics + controller at {args.rate_hz:g} Hz, median of {args.repeats} runs "
          f"of {args.sim_seconds:g} s simulated (N=1000: half that)\n")
    print("| backend | N | real-time factor (median) | min | max | vehicle-seconds / s |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, n, med, lo, hi in rows:
        print(f"| {name} | {n} | {med:.2f}x | {lo:.2f}x | {hi:.2f}x | {med * n:.0f} |")


if __name__ == "__main__":
    main()
