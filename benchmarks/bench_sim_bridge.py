"""Benchmark sim-bridge: CPU share per vehicle at --speed 1, end-to-end real-time factor, and
the MAVLink codec's per-message costs, and the world loop's cost per physics step without
sockets (``--world-counts``). Prints markdown tables.

    python3 benchmarks/bench_sim_bridge.py --counts 1 10 100 --duration-s 20
    python3 benchmarks/bench_sim_bridge.py --counts --world-counts 1 3 9 --world-sim-s 20

CPU is the whole process's (time.process_time: physics, controller, autopilots, packing,
sockets) over ``duration_s`` of wall time with every vehicle streaming its default telemetry
to a bound (never read) UDP sink, as PX4 SITL streams to 14540+i whether anyone listens or not.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import socket
import sys
import time
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink

from gcs_swarm.mavlink import FrameParser, Packer, SignatureVerifier, SigningKey
from sim_bridge.clock import SimClock
from sim_bridge.endpoint import PortPlan
from sim_bridge.world import SimBridge, SimConfig, build_world


def _free_plan(count: int) -> tuple[PortPlan, list[socket.socket]]:
    """A port plan whose API ports are free, with sink sockets bound on the remote ports."""
    for base in range(21000, 60000, 500):
        socks: list[socket.socket] = []
        try:
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            for s in socks:
                s.close()
            sinks = []
            for port in range(base + 200, base + 200 + min(count, 10)):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("127.0.0.1", port))
                sinks.append(s)
            return PortPlan(api_port_base=base, remote_port_base=base + 200), sinks
        except OSError:
            for s in socks:
                s.close()
            continue
    raise RuntimeError("no free ports")


async def _measure(count: int, speed: float, duration_s: float, fdm: str) -> dict[str, float]:
    plan, sinks = _free_plan(count)
    try:
        config = SimConfig(count=count, speed=speed, ports=plan, fdm=fdm)  # type: ignore[arg-type]
        async with SimBridge(config) as sim:
            await sim.wait_sim_time(min(1.0, duration_s * speed / 4), 60)  # warm up
            cpu0, wall0, sim0 = time.process_time(), time.monotonic(), sim.clock.now_s
            tx0 = sum(e.tx_datagrams for e in sim.endpoints)
            await asyncio.sleep(duration_s)  # a benchmark window, not a test wait
            cpu = time.process_time() - cpu0
            wall = time.monotonic() - wall0
            sim_s = sim.clock.now_s - sim0
            tx = sum(e.tx_datagrams for e in sim.endpoints) - tx0
    finally:
        for s in sinks:
            s.close()
    return {
        "cpu_core_pct": 100.0 * cpu / wall,
        "cpu_per_vehicle_pct": 100.0 * cpu / wall / count,
        "rtf": sim_s / wall,
        "msgs_per_vehicle_s": tx / sim_s / count if sim_s > 0 else 0.0,
    }


def _timed(obj: object, name: str, acc: list[float]) -> None:
    """Wrap obj.name (on the instance) so its wall time adds up in acc[0]."""
    fn = getattr(obj, name)

    def wrapper(*args: object, **kwargs: object) -> object:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[0] += time.perf_counter() - t0

    setattr(obj, name, wrapper)


def _world_run(count: int, sim_s: float) -> dict[str, float]:
    """``World.step`` alone (real autopilots, controller, rigid-body FDM, telemetry packed and
    discarded): EKF warm-up on the ground, take-off + arm of every vehicle at 4 s, hover."""
    clock = SimClock(1.0)
    world = build_world(SimConfig(count=count), lambda i, raw: None, clock)
    gcs = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    decoder = mavlink.MAVLink(None)

    def command(i: int, cmd: int, *params: float) -> mavlink.MAVLink_message:
        p = list(params) + [float("nan")] * (7 - len(params))
        msg = mavlink.MAVLink_command_long_message(i + 1, 1, cmd, 0, *p)
        return decoder.decode(bytearray(msg.pack(gcs)))

    flight = [0.0]
    _timed(world.controller, "compute", flight)
    _timed(world.fdm, "step", flight)
    steps = round(sim_s / world.dt_s)
    takeoff_step = round(4.0 / world.dt_s)
    t0 = time.perf_counter()
    for k in range(steps):
        if k == takeoff_step:
            for i in range(count):
                world._inbox.append((i, command(i, mavlink.MAV_CMD_NAV_TAKEOFF)))
                world._inbox.append((i, command(i, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)))
        world.step()
    wall = time.perf_counter() - t0
    airborne = int((world.state.pos_enu_m[:, 2] > 2.0).sum())
    return {
        "us_per_step": wall / steps * 1e6,
        "flight_us_per_step": flight[0] / steps * 1e6,
        "rtf": sim_s / wall,
        "airborne": airborne,
    }


def _world_table(counts: list[int], sim_s: float, repeats: int) -> list[str]:
    out = [
        f"World loop alone ({sim_s:g} s simulated, median of {repeats}; autopilot = the rest "
        "of World.step: autopilots, telemetry packing, link model)",
        "",
        "| vehicles | us / physics step | flight (controller + FDM) | autopilot + telemetry "
        "| max real-time factor | airborne at the end |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for count in counts:
        runs = sorted((_world_run(count, sim_s) for _ in range(repeats)), key=lambda r: r["rtf"])
        r = runs[len(runs) // 2]
        out.append(
            f"| {count} | {r['us_per_step']:.0f} | {r['flight_us_per_step']:.0f} | "
            f"{r['us_per_step'] - r['flight_us_per_step']:.0f} | {r['rtf']:.1f}x | "
            f"{r['airborne']:.0f}/{count} |"
        )
    return out


def _codec_table() -> list[str]:
    packer = Packer(1, 1)
    mav = packer.mav
    msg = mav.local_position_ned_encode(1000, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3)
    raw = packer.pack(msg)
    blob = raw * 20
    key = SigningKey(bytes(range(32)))
    spacker = Packer(1, 1, signing_key=key)
    n = 20000

    def per_msg(fn, count: int = 1) -> float:  # type: ignore[no-untyped-def]
        return timeit.timeit(fn, number=n // count) / n * 1e6

    parse_all = FrameParser()
    parse_skip = FrameParser(wanted_ids=set())
    rows = [
        ("pack (unsigned)", per_msg(lambda: packer.pack(msg))),
        ("pack (signed)", per_msg(lambda: spacker.pack(msg))),
        ("parse + decode", per_msg(lambda: parse_all.feed_datagram(blob), 20)),
        (
            "parse, id not wanted (header + CRC only)",
            per_msg(lambda: parse_skip.feed_datagram(blob), 20),
        ),
    ]
    signed = [spacker.pack(msg) for _ in range(n)]
    verifier_parser = FrameParser(verifier=SignatureVerifier(key))
    t0 = time.perf_counter()
    for r in signed:
        verifier_parser.feed_datagram(r)
    rows.append(("parse + verify signature + decode", (time.perf_counter() - t0) / n * 1e6))
    out = ["| codec operation | us / message |", "|---|---|"]
    out += [f"| {name} | {us:.2f} |" for name, us in rows]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--counts", type=int, nargs="*", default=[1, 10, 100])
    ap.add_argument("--duration-s", type=float, default=20.0, help="wall seconds per run")
    ap.add_argument("--rtf-duration-s", type=float, default=5.0, help="wall s per max-speed run")
    ap.add_argument("--fdm", choices=("rigid", "jsbsim"), default="rigid")
    ap.add_argument("--world-counts", type=int, nargs="*", default=[1, 3, 9])
    ap.add_argument("--world-sim-s", type=float, default=20.0, help="sim s per world run")
    ap.add_argument("--world-repeats", type=int, default=3)
    ap.add_argument("--no-codec", action="store_true", help="skip the codec table")
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    if not args.no_codec:
        print("\n".join(_codec_table()))
        print()
    if args.world_counts:
        print("\n".join(_world_table(args.world_counts, args.world_sim_s, args.world_repeats)))
        print()
    if not args.counts:
        return
    print(
        "| vehicles | CPU at --speed 1 (% of one core) | per vehicle (%) | telemetry msgs/s per "
        "vehicle | achieved RTF at --speed 1 | max real-time factor |"
    )
    print("|---|---|---|---|---|---|")
    for count in args.counts:
        real = asyncio.run(_measure(count, 1.0, args.duration_s, args.fdm))
        fast = asyncio.run(_measure(count, 1e6, args.rtf_duration_s, args.fdm))
        print(
            f"| {count} | {real['cpu_core_pct']:.1f} | {real['cpu_per_vehicle_pct']:.2f} | "
            f"{real['msgs_per_vehicle_s']:.0f} | {real['rtf']:.2f} | {fast['rtf']:.1f}x |",
            flush=True,
        )


if __name__ == "__main__":
    main()
