"""`fly` end to end with the built-in simulator (sim-bridge as a child process, UDP
loopback, sped up): phases, separation, outputs, tlog contents, nothing left armed."""

from __future__ import annotations

import csv
from collections import Counter

import numpy as np
import pytest
from pymavlink import mavutil
from test_fly_helpers import BARRIER3, fly_args, free_port_bases, read_summary, write_mission

from gcs_swarm.fly import run_fly

pytestmark = pytest.mark.integration

#: the built-in simulator runs in lockstep: as fast as possible, same flight as at 1x
SPEED = "max"
D_C = 0.5
PHASE_ORDER = ["connect", "preflight", "arm", "takeoff", "offboard", "join", "run", "end",
               "done"]


def test_barrier_mission_flies_end_to_end(tmp_path) -> None:
    mission = write_mission(tmp_path, BARRIER3.format(duration=10))
    out = tmp_path / "out"
    code = run_fly(fly_args(mission, out, speed=SPEED, sim_ports=free_port_bases(3)))
    summary = read_summary(out)
    events = summary["events"]
    assert code == 0, "\n".join(events)

    entered = [e.split(" phase ")[-1] for e in events if " info: phase " in e]
    assert entered == PHASE_ORDER[1:]
    for key in ("mission", "vehicles", "completed", "duration_s", "coverage_fraction",
                "min_separation_m", "max_speed_mps", "vehicles_lost", "final_cvt_error_m"):
        assert key in summary
    assert summary["mission"] == "barrier3" and summary["vehicles"] == 3
    assert summary["completed"] is True and summary["vehicles_lost"] == []
    assert summary["duration_s"] == pytest.approx(10.0, abs=0.2)
    assert summary["min_separation_flight_m"] >= D_C
    assert summary["min_separation_m"] >= D_C
    assert summary["max_speed_mps"] <= 2.6 + 0.3

    with (out / "trajectory.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["t", "vehicle", "x", "y", "z", "vx", "vy", "vz"]
    assert {int(r["vehicle"]) for r in rows} == {1, 2, 3}
    last = {int(r["vehicle"]): r for r in rows}  # each vehicle's last row
    for r in last.values():
        # on the barrier plane x = 6 (within a cell's width of it), inside its extent
        assert abs(float(r["x"]) - 6.0) < 1.0
        assert -0.5 < float(r["y"]) < 6.5 and 1.5 < float(r["z"]) < 6.5
    assert summary["final_cvt_error_m"] < 0.5
    # loopback in lockstep loses nothing: every vehicle's sequence numbers without a gap
    links = summary["links"]
    assert set(links["vehicles"]) == {"1", "2", "3"}
    for counts in links["vehicles"].values():
        assert counts["received"] > 1000 and counts["lost"] == 0 and counts["late"] == 0
    assert links["links"][0]["parser"]["crc_errors"] == 0
    assert (out / "trajectories_3d.png").stat().st_size > 0

    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    counts: Counter[str] = Counter()
    last_hb: dict[int, int] = {}
    track_ms: dict[int, list[int]] = {}  # GLOBAL_POSITION_INT.time_boot_ms per vehicle
    while (m := log.recv_match()) is not None:
        counts[m.get_type()] += 1
        if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            last_hb[m.get_srcSystem()] = m.base_mode
        if m.get_type() == "GLOBAL_POSITION_INT":
            track_ms.setdefault(m.get_srcSystem(), []).append(m.time_boot_ms)
    # at 20 Hz for >= 10 s to 3 vehicles
    assert counts["SET_POSITION_TARGET_LOCAL_NED"] >= 3 * 20 * 10
    assert counts["LOCAL_POSITION_NED"] >= 3 * 10 * 10
    # land at the end: every vehicle disarmed before the simulator was stopped
    assert set(last_hb) == {1, 2, 3}
    assert all(not (mode & 128) for mode in last_hb.values())
    # the track QGroundControl replays: every vehicle's GLOBAL_POSITION_INT at >= 2 Hz (the
    # issue's floor) from its first to the end; at the 5 Hz asked for, not PX4's default 50
    assert set(track_ms) == {1, 2, 3}
    for ms in track_ms.values():
        assert np.diff(ms).max() <= 500
        assert ms[-1] - ms[0] >= 10_000  # the whole flight, not only the start
        rate_hz = (len(ms) - 1) / ((ms[-1] - ms[0]) / 1000.0)
        assert 2.0 <= rate_hz < 10.0


def test_outputs_follow_the_telemetry_positions(tmp_path) -> None:
    """trajectory.csv is the vehicles' own LOCAL_POSITION_NED mapped to the mission frame:
    the first RUN rows sit near the positions JOIN left them at, not at the spawn points."""
    mission = write_mission(tmp_path, BARRIER3.format(duration=3))
    out = tmp_path / "out"
    assert run_fly(fly_args(mission, out, speed=SPEED, sim_ports=free_port_bases(3))) == 0
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data[:, 0].min() >= 0.0 and data[:, 0].max() <= 3.2
    # after JOIN, every vehicle is already at take-off altitude or above, near x = 6
    assert (data[:, 4] > 1.5).all()
    assert (np.abs(data[:, 2] - 6.0) < 1.5).all()
