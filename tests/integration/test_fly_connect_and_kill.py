"""`fly --connect` against a separately started `sim-bridge --count 3`, and the coordinator
killed with SIGKILL mid-mission: each vehicle's own offboard-loss failsafe takes over."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from test_fly_helpers import (
    BARRIER3,
    PX4_MODE_OFFBOARD,
    Listener,
    fly_args,
    fly_child,
    free_port_bases,
    read_summary,
    sim_bridge_child,
    stop,
    wait_for_line,
    write_mission,
)

pytestmark = pytest.mark.integration

SPEED = 5.0
COM_OF_LOSS_T_S = 1.0  # sim-bridge's (and PX4's) default


def _fly_then_sigkill(tmp_path) -> tuple[dict[int, float], dict[int, float], float,
                                          dict[int, float]]:
    """Fly barrier3 over --connect, SIGKILL the coordinator in RUN, then listen on its ports.
    Returns per vehicle the sim time of the first position heard, the sim time its mode
    left OFFBOARD, the kill->first-message slack (sim s), and the largest drift (m) from
    the first position over 10 sim seconds after leaving OFFBOARD."""
    ports = free_port_bases(3)
    sim = sim_bridge_child(3, SPEED, ports)
    fly = None
    listener = None
    try:
        mission = write_mission(tmp_path, BARRIER3.format(duration=200))
        urls = [f"udpin://127.0.0.1:{ports[1] + i}" for i in range(3)]
        fly = fly_child(fly_args(mission, tmp_path / "out", connect=urls, speed=SPEED,
                                 quiet=False))
        lines = wait_for_line(fly, lambda s: "phase run" in s, timeout_s=120)
        assert any("connected: vehicles [1, 2, 3]" in s for s in lines)
        fly.send_signal(signal.SIGKILL)
        killed_wall = time.monotonic()
        fly.wait(10)
        listener = Listener([ports[1] + i for i in range(3)])
        first_rx_wall: float | None = None
        last_rx_wall = 0.0
        first_s: dict[int, float] = {}
        left_s: dict[int, float] = {}
        start_pos: dict[int, np.ndarray] = {}
        max_drift: dict[int, float] = {1: 0.0, 2: 0.0, 3: 0.0}
        last_s: dict[int, float] = {}
        deadline = time.monotonic() + 60
        # watch each vehicle for 10 s of sim time after its mode left OFFBOARD
        while time.monotonic() < deadline and not (
            len(left_s) == 3 and all(last_s.get(i, 0) - left_s[i] >= 10.0 for i in left_s)
        ):
            for f in listener.poll():
                last_rx_wall = time.monotonic()
                if first_rx_wall is None:
                    first_rx_wall = last_rx_wall
                sid, msg = f.sys_id, f.msg
                if msg.get_type() == "LOCAL_POSITION_NED":
                    t = msg.time_boot_ms / 1000.0
                    p = np.array([msg.x, msg.y, msg.z])
                    first_s.setdefault(sid, t)
                    start_pos.setdefault(sid, p)
                    last_s[sid] = t
                    drift = float(np.linalg.norm(p - start_pos[sid]))
                    max_drift[sid] = max(max_drift[sid], drift)
                elif (msg.get_type() == "HEARTBEAT" and f.comp_id == 1 and sid in last_s
                      and msg.custom_mode != PX4_MODE_OFFBOARD and sid not in left_s):
                    left_s[sid] = last_s[sid]
        assert set(left_s) == {1, 2, 3}, f"still in OFFBOARD: {set(first_s) - set(left_s)}"
        assert first_rx_wall is not None
        # the kill -> first message wall time in sim time, at the rate the simulator really
        # ran while we listened (a loaded machine runs it below --speed; never above it)
        rate = min(SPEED, (max(last_s.values()) - min(first_s.values()))
                   / max(last_rx_wall - first_rx_wall, 1e-9))
        return first_s, left_s, (first_rx_wall - killed_wall) * rate, max_drift
    finally:
        if listener is not None:
            listener.close()
        if fly is not None and fly.poll() is None:
            fly.kill()
            fly.wait()
        stop(sim)


def test_sigkilled_coordinator_leaves_vehicles_to_their_failsafe(tmp_path) -> None:
    first_s, left_s, slack_s, _ = _fly_then_sigkill(tmp_path)
    # the kill happened at most (first rx - kill) wall seconds x K before the first message
    # we could hear, so this bounds the sim time from the kill to leaving OFFBOARD
    for sid in (1, 2, 3):
        assert left_s[sid] - first_s[sid] + slack_s <= COM_OF_LOSS_T_S + 1.0, sid


def test_sigkilled_coordinator_nothing_flies_away(tmp_path) -> None:
    *_, drift_m = _fly_then_sigkill(tmp_path)
    for sid in (1, 2, 3):
        assert drift_m[sid] < 10.0, (sid, drift_m[sid])


def test_fly_connect_to_separately_started_simulator(tmp_path) -> None:
    ports = free_port_bases(3)
    sim = sim_bridge_child(3, SPEED, ports)
    try:
        mission = write_mission(tmp_path, BARRIER3.format(duration=5))
        urls = [f"udpin://0.0.0.0:{ports[1] + i}" for i in range(3)]
        fly = fly_child(fly_args(mission, tmp_path / "out", connect=urls, speed=SPEED,
                                 quiet=False))
        try:
            out, err = fly.communicate(timeout=180)
        finally:
            if fly.poll() is None:
                fly.kill()
        assert fly.returncode == 0, out + err
        # no origin in the mission: the lowest system id's home, said and recorded
        assert "mission origin: the home of vehicle 1" in out, out
        summary = read_summary(tmp_path / "out")
        assert any("mission origin: the home of vehicle 1, the lowest system id of [1, 2, 3]"
                   in e for e in summary["events"])
        assert summary["mission_origin"]["source"] == "vehicle 1's home"
        assert "phase done" in out and "Traceback" not in err
    finally:
        stop(sim)


def _heard(listener: Listener, modes: dict[int, tuple[int, int]], sim_s: dict[int, float]
           ) -> None:
    """Fold the listener's frames into each vehicle's last (custom_mode, base_mode) and sim
    time (its last LOCAL_POSITION_NED)."""
    for f in listener.poll():
        name = f.msg.get_type()
        if name == "LOCAL_POSITION_NED":
            sim_s[f.sys_id] = f.msg.time_boot_ms / 1000.0
        elif name == "HEARTBEAT" and f.comp_id == 1:
            modes[f.sys_id] = (f.msg.custom_mode, f.msg.base_mode)


def test_sigstopped_coordinator_vehicles_leave_offboard_and_the_run_ends_safely(
        tmp_path) -> None:
    """The coordinator frozen (SIGSTOP, as a hung process) for 3 s of the vehicles' time in
    RUN: its setpoints stop, so every vehicle leaves OFFBOARD as after a kill; after SIGCONT
    the coordinator sees them out of OFFBOARD, ends the mission with its end action and
    writes its outputs. Watched on sim-bridge's GCS mirror (the coordinator's own ports are
    the coordinator's)."""
    ports = free_port_bases(3)
    mirror_base, mirror_remote = free_port_bases(3)
    sim = sim_bridge_child(3, 1.0, ports, "--gcs-mirror", "--mirror-port-base",
                           str(mirror_base), "--mirror-remote-port", str(mirror_remote))
    listener = Listener([mirror_remote])
    fly = None
    try:
        mission = write_mission(tmp_path, BARRIER3.format(duration=200))
        urls = [f"udpin://127.0.0.1:{ports[1] + i}" for i in range(3)]
        fly = fly_child(fly_args(mission, tmp_path / "out", connect=urls, speed=1.0,
                                 quiet=False))
        wait_for_line(fly, lambda s: "phase run" in s, timeout_s=120)
        modes: dict[int, tuple[int, int]] = {}
        sim_s: dict[int, float] = {}
        _heard(listener, modes, sim_s)
        fly.send_signal(signal.SIGSTOP)
        _heard(listener, modes, sim_s)
        stop_s = max(sim_s.values())
        left_s: dict[int, float] = {}
        deadline = time.monotonic() + 60
        # frozen until every vehicle shows it left OFFBOARD and 3 s of their time went by
        while time.monotonic() < deadline and not (
                len(left_s) == 3 and min(sim_s.values()) >= stop_s + 3.0):
            _heard(listener, modes, sim_s)
            for sid, (custom, _) in modes.items():
                if custom != PX4_MODE_OFFBOARD and sid not in left_s:
                    left_s[sid] = sim_s[sid]
        fly.send_signal(signal.SIGCONT)
        assert set(left_s) == {1, 2, 3}, modes
        for sid, t in left_s.items():
            # COM_OF_LOSS_T plus PX4's 0.1 s, seen at the next 1 Hz heartbeat
            assert t - stop_s <= COM_OF_LOSS_T_S + 0.1 + 1.0, (sid, t - stop_s)
        _, err = fly.communicate(timeout=180)
        assert "Traceback" not in err, err
        summary = read_summary(tmp_path / "out")
        assert summary["exit_code"] == fly.returncode != 0 and not summary["completed"]
        assert (tmp_path / "out" / "trajectory.csv").exists()
        # and every vehicle ends down and disarmed (the end action, or the vehicle's own)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (
                len(modes) == 3 and all(not base & 0x80 for _, base in modes.values())):
            _heard(listener, modes, sim_s)
        assert all(not base & 0x80 for _, base in modes.values()), modes
    finally:
        listener.close()
        if fly is not None and fly.poll() is None:
            fly.send_signal(signal.SIGCONT)
            fly.kill()
            fly.wait()
        stop(sim)
