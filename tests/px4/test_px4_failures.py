"""Failures on real PX4 SITL during `gcs-swarm fly --connect` of the crop field (3 instances
5 m apart, velocity setpoints), each test in its own network namespace:

- one PX4 instance SIGKILLed at task time 60 s: the coordinator drops it within its link
  timeout (+0.5 s), the two survivors re-partition F and the mission completes;
- the coordinator SIGKILLed at task time 60 s: every PX4 instance's own offboard-loss failsafe
  takes it out of OFFBOARD within 2 s, and none drifts more than 5 m (watched on PX4's GCS
  link, 14550, by a listener inside the namespace)."""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from crop_field import SPACING_M, write_mission
from sitl import Netns, fly_argv, px4_urls

from gcs_swarm.coordinator.phases import PhaseConfig

pytestmark = [pytest.mark.px4, pytest.mark.timeout(600)]

KILL_AT_TASK_S = 60.0
PX4_MODE_OFFBOARD = 6 << 16  # PX4 custom_mode: main mode 6 in bits 16..23
PX4_MODE_HOLD = (4 << 16) | (3 << 24)  # AUTO.LOITER
LINK_TIMEOUT_S = PhaseConfig.link_timeout_s
HEARTBEAT_PERIOD_S = 1.0  # PX4's HEARTBEAT rate, 1 Hz


class EventLog:
    """`fly`'s event lines read in a thread (stamped with the wall clock they arrived at)."""

    def __init__(self, proc) -> None:
        self.lines: list[tuple[float, str]] = []
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc) -> None:
        for line in proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip()))

    def wait_for(self, text: str, timeout_s: float) -> tuple[float, float]:
        """(wall s when read, mission s printed) of the first line containing ``text``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for wall, line in self.lines:
                if text in line:
                    return wall, float(line.split()[0])
            time.sleep(0.01)
        raise AssertionError(f"{text!r} not seen:\n" + "\n".join(s for _, s in self.lines[-40:]))


def _px4_logs(ns: Netns) -> str:
    """The end of each PX4 instance's console (for failure messages)."""
    return "\n".join(f"--- PX4 instance {i}:\n" + ns.px4_log(i)[-1500:] for i in range(3))


def _start_crop_field(ns: Netns, sitl: Path) -> tuple[object, EventLog, float, float]:
    ns.start_px4(sitl, 3, spacing_m=SPACING_M)
    fly = ns.popen(fly_argv(write_mission(ns.work, "velocity"), ns.work / "out", px4_urls(3)),
                   stderr=(ns.work / "fly.stderr").open("w"))
    log = EventLog(fly)
    try:
        run_wall, run_s = log.wait_for("phase run", timeout_s=120)
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{_px4_logs(ns)}") from None
    return fly, log, run_wall, run_s


def _sleep_until(wall_s: float) -> None:
    """Act at a planned instant of the mission (a schedule, not a wait for behaviour)."""
    while time.monotonic() < wall_s:
        time.sleep(min(0.01, max(0.0, wall_s - time.monotonic())))


def test_px4_instance_killed_is_dropped_and_survivors_finish(px4_sitl, netns) -> None:
    fly, log, run_wall, run_s = _start_crop_field(netns, px4_sitl)
    _sleep_until(run_wall + KILL_AT_TASK_S)
    os.kill(netns.px4_pids[2], signal.SIGKILL)  # instance 2 = system id 3
    kill_s = run_s + (time.monotonic() - run_wall)  # the mission clock is the wall clock
    assert fly.wait(600) == 0, "\n".join(s for _, s in log.lines[-40:]) + _px4_logs(netns)
    out = netns.work / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True
    assert summary["vehicles_lost"] == [3]
    drop_s = next(float(e.split()[0]) for e in summary["events"] if "vehicle 3 dropped" in e)
    # the link timeout runs from the last HEARTBEAT (PX4 sends 1 Hz), which came up to 1 s
    # before the kill; dropped within the timeout + 0.5 s of the kill
    assert LINK_TIMEOUT_S - HEARTBEAT_PERIOD_S <= drop_s - kill_s <= LINK_TIMEOUT_S + 0.5, (
        drop_s - kill_s)
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)  # t: task time
    drop_task_s = drop_s - run_s
    assert data[data[:, 1] == 3, 0].max() <= drop_task_s + 1.0 / 20 + 1e-6  # out of F's partition
    # re-partition: on strip 2 (task 50-90 s, F = 8 m wide moving south) three cells 8/3 m
    # wide put neighbours ~2.7 m apart across the lane; two cells of 4 m put the survivors
    # ~4 m apart. Means over >= 5 s average out PX4's 1-1.5 m lateral wander.

    def spread_m(a_s: float, b_s: float) -> float:
        rows = data[(data[:, 0] >= a_s) & (data[:, 0] < b_s)]
        x = {sid: rows[rows[:, 1] == sid, 2].mean() for sid in (1, 2)}
        return abs(x[1] - x[2])

    before, after = spread_m(53.0, 60.0), spread_m(drop_task_s + 10.0, 88.0)
    print(f"PX4 kill: dropped {drop_s - kill_s:.2f} s after the kill; survivors' spread "
          f"{before:.2f} m -> {after:.2f} m; coverage_fraction {summary['coverage_fraction']}")
    assert before == pytest.approx(8 / 3, abs=0.8), before
    assert after == pytest.approx(4.0, abs=0.8), after


def test_coordinator_killed_px4_leaves_offboard_and_holds(px4_sitl, netns) -> None:
    listen_file = netns.work / "listen.jsonl"
    listener = netns.python("tests/px4/listen.py", "--port", "14550", "--out", str(listen_file),
                            "--heartbeat-hz", "10")  # mode changes timed to 0.1 s
    assert listener.stdout is not None and listener.stdout.readline().strip() == "listening"
    fly, _log, run_wall, _ = _start_crop_field(netns, px4_sitl)
    _sleep_until(run_wall + KILL_AT_TASK_S)
    fly.send_signal(signal.SIGKILL)
    kill_wall = time.monotonic()
    fly.wait(10)
    watch_s = 10.0  # PX4 leaves OFFBOARD ~1.5 s after the kill and brakes within ~1 s

    def rows() -> list[dict]:
        text = listen_file.read_text()
        return [json.loads(s) for s in text.splitlines() if s.endswith("}")]

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        last = {r["sys"]: r["t"] for r in rows() if r["type"] == "LOCAL_POSITION_NED"}
        if len(last) == 3 and all(t >= kill_wall + watch_s for t in last.values()):
            break
        time.sleep(0.2)
    seen = rows()
    for sid in (1, 2, 3):
        beats = [r for r in seen if r["sys"] == sid and r["type"] == "HEARTBEAT"]
        assert any(r["custom_mode"] == PX4_MODE_OFFBOARD for r in beats if r["t"] < kill_wall)
        left = next(r for r in beats if r["t"] > kill_wall
                    and r["custom_mode"] != PX4_MODE_OFFBOARD)
        # the bound: out of OFFBOARD within 2 s (PX4: COM_OF_LOSS_T = 1 s, its log
        # shows the switch 1.1 s after the last setpoint). The heartbeats only bracket the
        # switch: it came after the last one still in OFFBOARD and by the first one out of
        # it, and PX4 may keep its HEARTBEAT at 1 Hz whatever rate was asked for. So the last
        # OFFBOARD heartbeat must come before the bound, and the first one out within one
        # heartbeat interval (as measured on this vehicle's own heartbeats) after it.
        still = [r["t"] for r in beats if kill_wall < r["t"] < left["t"]]
        last_in_s = (max(still) if still else kill_wall) - kill_wall
        period_s = float(np.median(np.diff([r["t"] for r in beats])))
        assert last_in_s < 2.0, (sid, last_in_s)
        assert left["t"] - kill_wall <= 2.0 + period_s, (sid, left["t"] - kill_wall, period_s)
        # fly's preflight wrote COM_OBL_RC_ACT = 5 (Hold): PX4 brakes and holds altitude
        assert left["custom_mode"] == PX4_MODE_HOLD
        pos = [r for r in seen if r["sys"] == sid and r["type"] == "LOCAL_POSITION_NED"]
        at_kill = next(p for p in reversed(pos) if p["t"] <= kill_wall)
        after = [p for p in pos if kill_wall < p["t"] <= kill_wall + watch_s]
        assert after, sid
        drift = max(math.dist((p["x"], p["y"], p["z"]), (at_kill["x"], at_kill["y"],
                                                         at_kill["z"])) for p in after)
        assert drift <= 5.0, (sid, drift)
        print(f"coordinator kill: vehicle {sid} left OFFBOARD {left['t'] - kill_wall:.2f} s "
              f"after the kill (mode {left['custom_mode']:#x}), drift {drift:.2f} m")
