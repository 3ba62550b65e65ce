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
