"""Time the coordinator core's control tick and telemetry path in one process, without sockets.

    python3 benchmarks/bench_core_tick.py --counts 100 250

The same mission, session and `CoordinatorCore` as ``bench_coordinator.py`` (velocity form,
put straight into RUN), fed every vehicle's LOCAL_POSITION_NED before each tick and the slow
streams (HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE, BATTERY_STATUS) every tenth, as packed
datagrams through ``receive_datagram``; each tick is ``handle_timer`` + ``datagrams_to_send``.
Reported: the fastest tick and its 10th percentile and median over ``--ticks`` ticks, and the
same for one LOCAL_POSITION_NED datagram. On a shared machine the minimum and the low
percentiles are what the code costs; the median is what the machine let it have. Compare two
trees by running this file from each (``cd TREE && PYTHONPATH=TREE python3 ...``), alternating.
``--idle-ms 20`` sleeps before each tick as the 50 Hz loop does: what a tick costs on waking.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_coordinator import _mission_text, _sys_ids

from gcs_swarm.coordinator.core import CoordinatorCore, LinkSpec
from gcs_swarm.coordinator.lifecycle import VehicleLifecycle, VehicleState
from gcs_swarm.coordinator.phases import Phase
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mavlink import Packer
from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.loader import load_mission

SPACING_M = 2.0
PERIOD_S = 0.02  # the mission's 50 Hz


def run(n: int, ticks: int, idle_s: float = 0.0) -> dict[str, float]:
    """Tick and datagram timings (ms, us) for n vehicles; ``idle_s``: sleep this long before
    each tick (as between ticks at 50 Hz: the tick then starts with caches others used)."""
    tmp = Path(tempfile.mkdtemp())
    (tmp / "m.yaml").write_text(_mission_text(n, "velocity"))
    session = CoordinatorSession(load_mission(tmp / "m.yaml"), expected_ids=_sys_ids(n))
    core = CoordinatorCore(session, [LinkSpec()])
    side = math.ceil(math.sqrt(n))
    packers = [Packer(sid, 1) for sid in _sys_ids(n)]
    paths = [(0, ("127.0.0.1", 20000 + i)) for i in range(n)]

    def position(i: int, t_ms: int) -> bytes:
        x = SPACING_M * (i // side) + 1.0 + 0.01 * math.sin(t_ms * 1e-3 + i)
        y = SPACING_M * (i % side) + 1.0
        return packers[i].pack(mavlink2.MAVLink_local_position_ned_message(
            t_ms, x, y, -2.0, 0.01, 0.0, 0.0))

    def status(i: int) -> list[bytes]:
        msgs = [mavlink2.MAVLink_heartbeat_message(2, 12, 1 | 128, 6 << 16, 4, 3),
                mavlink2.MAVLink_sys_status_message(
                    0x20, 0x20, 0x10000020, 200, 12000, -1, 80, 0, 0, 0, 0, 0, 0),
                mavlink2.MAVLink_extended_sys_state_message(0, 2),
                mavlink2.MAVLink_battery_status_message(
                    0, 0, 0, 2000, [4000] * 3 + [0xFFFF] * 7, -1, -1, -1, 80)]
        return [packers[i].pack(m) for m in msgs]

    origin = mavlink2.MAVLink_gps_global_origin_message(473977420, 85455940, 488000, 0)
    for i in range(n):
        for raw in [*status(i), packers[i].pack(origin), position(i, 0)]:
            core.receive_datagram(raw, paths[i], 0.0)
    if not all(v.pos_enu_m is not None for v in session.fleet.vehicles.values()):
        raise RuntimeError("a vehicle has no position")
    ph = session.phases  # as bench_coordinator: every vehicle a member, phase RUN
    ph.plans = {sid: VehicleLifecycle(sid, session.fleet, ph.config,
                                      lambda t, level, text: ph.note(text, level))
                for sid in session.fleet.vehicles}
    for plan in ph.plans.values():
        plan.state, plan.was_member = VehicleState.MEMBER, True
    ph.phase, ph.run_start_s = Phase.RUN, 0.0
    frames = [[position(i, 20 * k) for i in range(n)] for k in range(30)]
    slow = [(raw, paths[i]) for i in range(n) for raw in status(i)]
    gc.collect()
    gc.freeze()  # as fly does
    tick_s: list[float] = []
    datagram_s: list[float] = []
    now_s = 0.0
    for k in range(ticks + 50):  # the first 50: warm-up
        now_s += PERIOD_S
        t0 = time.perf_counter()
        for i in range(n):
            core.receive_datagram(frames[k % 30][i], paths[i], now_s)
        per_datagram = (time.perf_counter() - t0) / n
        if k % 10 == 0:
            for raw, path in slow:
                core.receive_datagram(raw, path, now_s)
        if idle_s:
            time.sleep(idle_s)
        t0 = time.perf_counter()
        core.handle_timer(now_s)
        core.datagrams_to_send(now_s)
        if k >= 50:
            tick_s.append(time.perf_counter() - t0)
            datagram_s.append(per_datagram)
    if session.stats.setpoints < n * ticks:
        raise RuntimeError(f"{session.stats.setpoints} setpoints in {ticks} ticks of {n}")
    ms, us = np.array(tick_s) * 1e3, np.array(datagram_s) * 1e6
    return {"tick_min": float(ms.min()), "tick_p10": float(np.percentile(ms, 10)),
            "tick_p50": float(np.median(ms)), "dg_min": float(us.min()),
            "dg_p50": float(np.median(us))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[100, 250])
    ap.add_argument("--ticks", type=int, default=500)
    ap.add_argument("--idle-ms", type=float, default=0.0,
                    help="sleep before each tick, ms (20: as between ticks at 50 Hz)")
    args = ap.parse_args()
    print("| vehicles | tick min ms | tick p10 ms | tick p50 ms | LOCAL_POSITION_NED datagram "
          "min us | p50 us |")
    print("|---|---|---|---|---|---|")
    for n in args.counts:
        r = run(n, args.ticks, args.idle_ms / 1000.0)
        print(f"| {n} | {r['tick_min']:.3f} | {r['tick_p10']:.3f} | {r['tick_p50']:.3f} | "
              f"{r['dg_min']:.2f} | {r['dg_p50']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
