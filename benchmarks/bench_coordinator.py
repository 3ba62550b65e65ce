"""Benchmark the coordinator's tick with N simulated vehicles at 50 Hz over real loopback UDP.

    python3 benchmarks/bench_coordinator.py --counts 10 100 250 --duration-s 10

A generator process sends each vehicle's telemetry from its own source port (system ids 1..N,
skipping the coordinator's 245) at the rates `fly` requests (LOCAL_POSITION_NED 30 Hz,
SYS_STATUS and EXTENDED_SYS_STATE 2 Hz, ATTITUDE, ATTITUDE_TARGET and GLOBAL_POSITION_INT 5 Hz,
HEARTBEAT and BATTERY_STATUS 1 Hz, GPS_GLOBAL_ORIGIN 0.5 Hz; with ``--form attitude``:
LOCAL_POSITION_NED and ATTITUDE_QUATERNION at 50 Hz), each vehicle armed, in the air and in
OFFBOARD. The coordinator process is `fly`'s: the same `FlyApp` (udpin transport,
`CoordinatorCore` with its parsers, wanted ids and path table, the same `CoordinatorSession`),
put straight into the RUN phase (MAVLink start-up is not what is measured), run by `fly`'s own
free-running control loop (`FlyApp._free`: 50 Hz on the monotonic clock, each tick's telemetry
read just before it).

Measured over the window: CPU of the coordinator process (time.process_time: socket reads,
parsing, the session's state updates, partition, control law, safety layer, encoding and
sending) as a share of one core, and its user / system split (getrusage); tick time
(`FlyApp.tick`: phase step + partition + control + encode + send) p50/p99; telemetry lost =
datagrams the generator sent minus those the coordinator's sockets received; setpoints per
vehicle per second; wake-ups per second (voluntary context switches: the event loop going
back to sleep). A loaded machine shows up as fewer than 50 ticks/s and telemetry lost: such
a run measures the machine, not the coordinator.
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import math
import multiprocessing as mp
import resource
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_swarm.clocks import MissionClock
from gcs_swarm.coordinator.lifecycle import VehicleLifecycle, VehicleState
from gcs_swarm.coordinator.phases import Phase
from gcs_swarm.coordinator.session import GCS_SYSTEM_ID, CoordinatorSession
from gcs_swarm.fly import FlyApp
from gcs_swarm.mavlink import Packer
from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.loader import load_mission

ORIGIN = (47.397742, 8.545594, 488.0)


def _sys_ids(n: int) -> list[int]:
    """1..N, skipping the coordinator's own id 245 (a MAVLink network shares one id space)."""
    ids = [k for k in range(1, 256) if k != GCS_SYSTEM_ID][:n]
    if len(ids) < n:
        raise ValueError(f"at most {len(ids)} vehicles fit in MAVLink's system ids")
    return ids
PX4_OFFBOARD = 6 << 16
SPACING_M = 2.0


def _mission_text(n: int, form: str) -> str:
    side = math.ceil(math.sqrt(n))
    size = SPACING_M * side
    pts = [[SPACING_M * (k % side) + 1.0, SPACING_M * (k // side) + 1.0, 2.0] for k in range(n)]
    return f"""\
name: bench-{n}
frame: local
origin: {{lat: {ORIGIN[0]}, lon: {ORIGIN[1]}, alt: {ORIGIN[2]}}}
duration: 86400
vehicles:
  count: {n}
  initial_positions: {pts}
  max_speed: 3.0
  sensing_range: 2.0
  comm_range: 10.0
control:
  law: repulsive
  gains: [1.0, 1.0, 1.0]
  repulsion: {{gains: [1, 1, 1], distance: 0.5}}
  rate_hz: 50
  setpoint: {form}
task:
  path:
    polygon: [[0, 0, 2], [{size}, 0, 2], [{size}, {size}, 2], [0, {size}, 2]]
    waypoints: [[0, 0, 2], [0, 1000, 2]]
    speed: 0.5
    max_accel: 0.5
"""


def _generator(n: int, port: int, form: str, duration_s: float, sent: Any) -> None:
    """Send every vehicle's telemetry from its own socket until ``duration_s`` has passed."""
    side = math.ceil(math.sqrt(n))
    socks, packers = [], []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    packers = [Packer(sid, 1) for sid in _sys_ids(n)]
    att = form == "attitude"
    pos_hz = 50.0 if att else 30.0
    # (period s, builder(vehicle index, t_ms)) per stream
    lat, lon, alt = ORIGIN

    def local(i: int, t_ms: int) -> mavlink2.MAVLink_message:
        x = SPACING_M * (i // side) + 1.0 + 0.01 * math.sin(t_ms * 1e-3 + i)
        y = SPACING_M * (i % side) + 1.0
        return mavlink2.MAVLink_local_position_ned_message(t_ms, x, y, -2.0, 0.01, 0.0, 0.0)

    streams: list[tuple[float, object]] = [
        (1.0 / pos_hz, local),
        (1.0, lambda i, t: mavlink2.MAVLink_heartbeat_message(2, 12, 1 | 128, PX4_OFFBOARD, 4, 3)),
        (0.5, lambda i, t: mavlink2.MAVLink_sys_status_message(
            0x20, 0x20, 0x10000020 | 0x20, 200, 12000, -1, 80, 0, 0, 0, 0, 0, 0)),
        (0.5, lambda i, t: mavlink2.MAVLink_extended_sys_state_message(0, 2)),
        (1.0, lambda i, t: mavlink2.MAVLink_battery_status_message(
            0, 0, 0, 2000, [4000] * 3 + [0xFFFF] * 7, -1, -1, -1, 80)),
        (2.0, lambda i, t: mavlink2.MAVLink_gps_global_origin_message(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1e3), 0)),
        # for flight.tlog's attitude and thrust figures (checked and logged, not decoded)
        (0.2, lambda i, t: mavlink2.MAVLink_attitude_message(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
        (0.2, lambda i, t: mavlink2.MAVLink_attitude_target_message(
            t, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.59)),
        # for flight.tlog's track (QGroundControl's replay)
        (0.2, lambda i, t: mavlink2.MAVLink_global_position_int_message(
            t, round(lat * 1e7), round(lon * 1e7), round((alt + 2.0) * 1e3), 2000, 0, 0, 0,
            0)),
    ]
    if att:
        streams.append((1.0 / 50.0, lambda i, t: mavlink2.MAVLink_attitude_quaternion_message(
            t, 0.7071068, 0.0, 0.0, 0.7071068, 0.0, 0.0, 0.0)))
    rng = np.random.default_rng(0)
    # each vehicle's streams start at a random phase (PX4 instances are not in lock-step)
    due = [[float(rng.uniform(0, p)) for p, _ in streams] for _ in range(n)]
    addr = ("127.0.0.1", port)
    t0 = time.monotonic()
    count = 0
    while True:
        now = time.monotonic() - t0
        if now >= duration_s:
            break
        t_ms = int(now * 1000)
        for i in range(n):
            d = due[i]
            for k, (period, build) in enumerate(streams):
                if d[k] <= now:
                    d[k] += period
                    try:
                        socks[i].sendto(packers[i].pack(build(i, t_ms)), addr)  # type: ignore[operator]
                        count += 1
                    except BlockingIOError:
                        pass
        time.sleep(0.002)
    sent.value = count
    for s in socks:
        s.close()


class _Profiler:
    """cProfile (FILE.prof, pstats) or pyinstrument (FILE.txt/.html) over the measured window,
    inside the coordinator's own process (socket callbacks included: one thread)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self._prof: Any = None

    def start(self) -> None:
        if self.path is None:
            return
        if self.path.suffix in (".txt", ".html"):
            from pyinstrument import Profiler  # optional: pip install pyinstrument

            self._prof = Profiler(interval=0.0005, async_mode="disabled")
        else:
            import cProfile

            self._prof = cProfile.Profile()
        self._prof.start() if hasattr(self._prof, "start") else self._prof.enable()

    def stop(self) -> None:
        prof, path = self._prof, self.path
        if prof is None or path is None:
            return
        self._prof = None
        if path.suffix in (".txt", ".html"):
            prof.stop()
            path.write_text(prof.output_html() if path.suffix == ".html"
                            else prof.output_text(unicode=False, color=False))
        else:
            prof.disable()
            prof.dump_stats(str(path))


def run_one(n: int, form: str, duration_s: float, warmup_s: float,
            profile: Path | None = None) -> dict[str, float]:
    """One benchmark run; returns the table row's numbers. ``profile``: see `_Profiler`."""
    import tempfile

    tmp = Path(tempfile.mkdtemp())
    (tmp / "m.yaml").write_text(_mission_text(n, form))
    mission = load_mission(tmp / "m.yaml")
    session = CoordinatorSession(mission, expected_ids=_sys_ids(n))
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    clock = MissionClock(1.0)
    app = FlyApp(session, [f"udpin://127.0.0.1:{port}"], clock, None, None)
    ctx = mp.get_context("spawn")
    sent = ctx.Value("q", 0)
    gen = ctx.Process(
        target=_generator, args=(n, port, form, warmup_s + duration_s + 0.5, sent))
    profiler = _Profiler(profile)

    async def main() -> dict[str, float]:
        gc.collect()
        gc.freeze()  # as run_fly does before flying
        clock.start()
        await app.open()
        gen.start()
        # every vehicle heard with a position: put the session straight into RUN
        deadline = time.monotonic() + 30.0
        fleet = session.fleet
        while time.monotonic() < deadline:
            if len(fleet.vehicles) == n and all(
                    v.pos_enu_m is not None for v in fleet.vehicles.values()):
                break
            await asyncio.sleep(0.05)
        else:
            raise RuntimeError(f"only {len(fleet.vehicles)} of {n} vehicles heard")
        ph = session.phases
        ph.plans = {sid: VehicleLifecycle(sid, fleet, ph.config,
                                          lambda t, level, text: ph.note(text, level))
                    for sid in fleet.vehicles}
        for plan in ph.plans.values():
            plan.state, plan.was_member = VehicleState.MEMBER, True
        ph.phase, ph.run_start_s = Phase.RUN, clock.now_s()
        ticks: list[float] = []
        measuring = False
        fly_tick = app.tick

        def timed_tick(now_s: float) -> None:  # fly's own tick, timed
            t0 = time.perf_counter()
            fly_tick(now_s)
            if measuring:
                ticks.append(time.perf_counter() - t0)

        app.tick = timed_tick  # type: ignore[method-assign]
        control = asyncio.get_running_loop().create_task(app._free())  # fly's control loop
        await asyncio.sleep(warmup_s)
        cpu0, sp0 = time.process_time(), session.stats.setpoints
        ru0 = resource.getrusage(resource.RUSAGE_SELF)
        measuring = True
        profiler.start()
        await asyncio.sleep(duration_s)
        profiler.stop()
        measuring = False
        cpu = time.process_time() - cpu0
        ru1 = resource.getrusage(resource.RUSAGE_SELF)
        setpoints = session.stats.setpoints - sp0
        control.cancel()
        lost_ph = [sid for sid, p in ph.plans.items() if not p.active]
        # drain what is still in flight, then compare counts
        gen_end = time.monotonic() + 10.0
        while gen.is_alive() and time.monotonic() < gen_end:  # noqa: ASYNC110 (a process)
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.2)
        rx = app.transports[0].rx_datagrams  # type: ignore[attr-defined]
        await app.close()
        arr = np.array(ticks) * 1e3
        return {"n": n, "cpu_pct": 100.0 * cpu / duration_s,
                "p50_ms": float(np.percentile(arr, 50)),
                "p99_ms": float(np.percentile(arr, 99)), "max_ms": float(arr.max()),
                "ticks_hz": len(arr) / duration_s, "sent": float(sent.value), "rx": float(rx),
                "sp_hz": setpoints / n / duration_s, "dropped": float(len(lost_ph)),
                "user_pct": 100.0 * (ru1.ru_utime - ru0.ru_utime) / duration_s,
                "sys_pct": 100.0 * (ru1.ru_stime - ru0.ru_stime) / duration_s,
                "wakeups_hz": (ru1.ru_nvcsw - ru0.ru_nvcsw) / duration_s}

    try:
        return asyncio.run(main())
    finally:
        if gen.is_alive():
            gen.terminate()
        if gen.pid is not None:
            gen.join(5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[10, 100, 250])
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--warmup-s", type=float, default=2.0)
    ap.add_argument("--form", choices=["velocity", "position", "attitude"], default="velocity")
    ap.add_argument("--profile", type=Path, metavar="FILE",
                    help="profile the coordinator over each window: FILE.prof (cProfile "
                    "pstats) or FILE.txt/.html (pyinstrument); the vehicle count is added "
                    "to the name, e.g. prof-100.prof")
    args = ap.parse_args()
    print(f"coordinator tick at 50 Hz, {args.form} form, {args.duration_s:g} s window, real "
          "loopback UDP from a generator process\n")
    print("| vehicles | CPU % of one core (user + sys) | tick p50 ms | tick p99 ms | tick max ms "
          "| ticks/s | setpoints/vehicle/s | telemetry sent | received | lost | wake-ups/s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.counts:
        prof = (None if args.profile is None
                else args.profile.with_name(f"{args.profile.stem}-{n}{args.profile.suffix}"))
        r = run_one(n, args.form, args.duration_s, args.warmup_s, prof)
        print(f"| {n} | {r['cpu_pct']:.1f} ({r['user_pct']:.1f} + {r['sys_pct']:.1f}) | "
              f"{r['p50_ms']:.2f} | {r['p99_ms']:.2f} | {r['max_ms']:.2f} | {r['ticks_hz']:.1f} | "
              f"{r['sp_hz']:.1f} | {r['sent']:.0f} | {r['rx']:.0f} | {r['sent'] - r['rx']:.0f} | "
              f"{r['wakeups_hz']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
