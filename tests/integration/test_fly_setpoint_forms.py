"""The position and attitude setpoint forms flown with `fly` on the built-in simulator: a
shortened sitl-crop-field (two strips of a 16 x 20 m field, a corner, the paper's gains) must
be covered, and flight.tlog must hold only that form's setpoints for every vehicle during the
task: SET_POSITION_TARGET_LOCAL_NED at the partition rate (20 Hz), or SET_ATTITUDE_TARGET
(section 8's tracking law in the coordinator) at >= 50 Hz of mission time."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from test_fly_helpers import fly_args, footprint_coverage, free_port_bases, read_summary

from gcs_swarm.fly import run_fly

pytestmark = pytest.mark.integration

MISSION = Path(__file__).parents[2] / "missions/paper/sitl-crop-field.yaml"
#: the built-in simulator runs in lockstep: as fast as possible, same flight as at 1x
SPEED = "max"
D_C = 0.5


def _short_crop_field(tmp: Path, form: str) -> Path:
    text = MISSION.read_text()
    for old, new in (
        ("setpoint: velocity", f"setpoint: {form}"),
        ("duration: 190", "duration: 52"),
        ("""    waypoints: [[0, 0, 2], [0, 38, 2], [8, 38, 2], [8, 0, 2], [16, 0, 2], [16, 38, 2],
                [24, 38, 2], [24, 0, 2]]""",
         "    waypoints: [[0, 0, 2], [0, 18, 2], [8, 18, 2], [8, 0, 2]]"),
        ("field: [[0, 0, 0], [32, 0, 0], [32, 40, 0], [0, 40, 0]]",
         "field: [[0, 0, 0], [16, 0, 0], [16, 20, 0], [0, 20, 0]]"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp / "crop-short.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("form", "message", "min_rate_hz"), [
    ("position", "SET_POSITION_TARGET_LOCAL_NED", 19.0),
    ("attitude", "SET_ATTITUDE_TARGET", 50.0),
])
def test_short_crop_field_is_covered_in_each_form(tmp_path, form, message, min_rate_hz) -> None:
    out = tmp_path / "out"
    code = run_fly(fly_args(_short_crop_field(tmp_path, form), out, speed=SPEED,
                            sim_ports=free_port_bases(3)))
    summary = read_summary(out)
    events = summary["events"]
    assert code == 0, "\n".join(events)
    assert summary["setpoint_form"] == form

    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert footprint_coverage(data[:, 2:4], 16, 20) >= 0.99
    # along the first strip the swarm moves north at g0 = 1 m/s, at the 2 m survey height
    strip = (data[:, 0] > 5) & (data[:, 0] < 17)
    assert data[strip, 6].mean() == pytest.approx(1.0, abs=0.15)
    assert np.abs(data[strip, 4] - 2.0).max() < 1.2  # vertical stagger of take-off removed
    # the corner at task time 20 s: north along the strip, then east to the next one
    turn = data[(data[:, 0] > 22) & (data[:, 0] < 28)]
    assert turn[:, 5].mean() > 0.5 and abs(turn[:, 6].mean()) < 0.3
    assert summary["min_separation_flight_m"] >= D_C
    assert np.linalg.norm(data[:, 5:8], axis=1).max() <= 3.5

    # the tlog: only this form's setpoints to every vehicle during the task, at its rate of
    # mission time (their time_boot_ms is the coordinator's mission clock, ms)
    run_start = next(float(e.split()[0]) for e in events if e.endswith("phase run"))
    run_end = next(float(e.split()[0]) for e in events if e.endswith("phase end"))
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    stamps: dict[int, list[float]] = {1: [], 2: [], 3: []}
    others = 0
    thrusts: list[float] = []
    accels: list[float] = []
    while (msg := log.recv_match(type=["SET_ATTITUDE_TARGET",
                                       "SET_POSITION_TARGET_LOCAL_NED"])) is not None:
        t = msg.time_boot_ms / 1000.0
        if not run_start <= t <= run_end:
            continue
        if msg.get_type() != message:
            others += 1
            continue
        stamps[msg.target_system].append(t)
        if form == "attitude":
            thrusts.append(msg.thrust)
        elif t < run_end:  # position + velocity + acceleration ff + yaw (MAVSDK's 0x0800);
            assert msg.type_mask == 0x0800, hex(msg.type_mask)  # (at the end: holds)
            accels.append(math.hypot(msg.afx, msg.afy, msg.afz))
    assert others == 0
    if form == "position":  # F(t)'s acceleration: 0 cruising, max_accel 0.5 m/s^2 at corners
        assert max(accels) == pytest.approx(0.5, abs=1e-3) and np.median(accels) < 1e-6
    for sid, ts in stamps.items():
        assert len(ts) / (run_end - run_start) >= min_rate_hz, sid
        assert np.diff(ts).max() < 0.5, sid  # never a gap near PX4's offboard timeout
    # attitude.png and thrust.png: ATTITUDE and ATTITUDE_TARGET streamed at fly's low plot
    # rate (5 Hz asked; 4 Hz allows for the stream's phase at the window's ends)
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    plot_msgs: dict[tuple[str, int], int] = {}
    while (msg := log.recv_match(type=["ATTITUDE", "ATTITUDE_TARGET"])) is not None:
        if run_start <= msg.time_boot_ms / 1000.0 <= run_end:
            key = (msg.get_type(), msg.get_srcSystem())
            plot_msgs[key] = plot_msgs.get(key, 0) + 1
    # (ATTITUDE_TARGET is the flight controller's in every mode, as PX4's)
    for kind in ("ATTITUDE", "ATTITUDE_TARGET"):
        for sid in (1, 2, 3):
            assert plot_msgs.get((kind, sid), 0) / (run_end - run_start) >= 4.0, (kind, sid)
    assert (out / "attitude.png").exists() and (out / "thrust.png").exists()
    if form == "position":  # the controller's own thrust: the X500 hovers at 0.592
        from gcs_swarm.output.tlog_reader import read_flight_attitude

        for sid, series in read_flight_attitude(out / "flight.tlog").thrust.items():
            assert series.source == "ATTITUDE_TARGET"
            assert np.median(series.thrust) == pytest.approx(0.592, abs=0.05), sid
    if form == "attitude":
        # the law's collective thrust sits at the X500's hover fraction (0.592) while it
        # cruises, and never drops below MIN_UP_ACCEL (0.3 g x 0.592) or saturates
        assert np.median(thrusts) == pytest.approx(0.592, abs=0.05)
        assert min(thrusts) > 0.15 and max(thrusts) < 1.0
