"""`gcs-swarm watch OUT_DIR --web`: a finished `fly` run (built-in simulator, --speed max)
replayed on the page's WebSocket: every state's vehicles are where trajectory.csv has them at
the state's task time, the covered ground grows to the run's coverage map, the events come in
as the replay reaches them, and commands are refused."""

from __future__ import annotations

import asyncio
import json
import re
import subprocess
import sys
from pathlib import Path

import aiohttp
import numpy as np
import pytest
from test_fly_helpers import ROOT, fly_args, free_port_bases, stop, write_mission

from gcs_swarm.fly import run_fly
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.coverage_map import coverage_map_for
from gcs_swarm.output.files import read_trajectory
from gcs_swarm.output.metrics import Track

pytestmark = pytest.mark.integration

#: F = 6 x 2 m carried 12 m north over a 6 x 14 m field, 3 vehicles with a 2.5 m footprint
MISSION = """\
name: watch-strip
frame: local
seed: 5
duration: 16
vehicles:
  count: 3
  initial_positions: [[1, -3, 0], [3, -3, 0], [5, -3, 0]]
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 10.0
  footprint_width: 2.5
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 20
  setpoint: velocity
task:
  path:
    polygon: [[0, 0, 2], [6, 0, 2], [6, 2, 2], [0, 2, 2]]
    waypoints: [[0, 0, 2], [0, 12, 2]]
    speed: 1.0
    max_accel: 0.5
    field: [[0, 0, 0], [6, 0, 0], [6, 14, 0], [0, 14, 0]]
end_action: land
"""
WAIT_S = 120.0  # wall seconds for the replay (16 s of task at 5x: 3.2 s) on a slow machine


def _track(out: Path) -> Track:
    t, ids, pos, vel = read_trajectory(out / "trajectory.csv")
    times, sys_ids = np.unique(t), sorted(set(ids.tolist()))
    col = {sid: k for k, sid in enumerate(sys_ids)}
    row = np.searchsorted(times, t)
    p = np.full((len(times), len(sys_ids), 3), np.nan)
    v = np.zeros_like(p)
    alive = np.zeros(p.shape[:2], dtype=bool)
    cols = np.array([col[i] for i in ids])
    p[row, cols], v[row, cols], alive[row, cols] = pos, vel, True
    return Track(times, p, v, alive, tuple(sys_ids))


async def _replay(url: str) -> tuple[list[dict], dict]:
    states: list[dict] = []
    async with asyncio.timeout(WAIT_S), aiohttp.ClientSession() as http, \
            http.ws_connect(url.replace("http://", "ws://") + "ws") as ws:
        async for msg in ws:
            data = json.loads(msg.data)
            if data["type"] == "state":
                states.append(data)
                if data["finished"]:
                    await ws.send_json({"type": "command", "id": 7, "name": "land-all"})
            elif data["type"] == "reply":
                return states, data
    raise AssertionError("the replay's stream ended")


def test_watch_replays_a_finished_run_where_the_trajectory_has_it(tmp_path: Path) -> None:
    mission_path = write_mission(tmp_path, MISSION)
    out = tmp_path / "out"
    assert run_fly(fly_args(mission_path, out, speed="max", sim_ports=free_port_bases(3))) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mission_file"] == str(mission_path.resolve())
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_swarm.cli", "watch", str(out), "--web", "127.0.0.1:0",
         "--speed", "5"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()  # the first thing watch says: where the page is
        m = re.search(r"watch: (http://127\.0\.0\.1:\d+/)", line)
        assert m, line
        states, reply = asyncio.run(_replay(m.group(1)))
    finally:
        stop(proc)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
    assert reply["accepted"] is False and "a replay flies nothing" in reply["text"]
    t, ids, pos, _vel = read_trajectory(out / "trajectory.csv")
    times = np.unique(t)
    for st in states:
        shown = st["cells_t_s"]  # the recorded tick the state shows
        if shown is None:
            continue
        assert shown <= st["task_s"] + 0.5e-3 and shown in times
        here = {int(i): p for i, p, tt in zip(ids, pos, t, strict=True) if tt == shown}
        for v in st["vehicles"]:
            if v["sys_id"] in here:  # exactly the trajectory's row (mm: the stream's rounding)
                assert np.allclose(v["pos_enu_m"], here[v["sys_id"]], atol=0.5e-3)
                assert v["status"] == "flying"
        assert sorted(c["sys_id"] for c in st["cells"]) == sorted(here)
    task_s = [st["task_s"] for st in states]
    assert np.all(np.diff(task_s) >= 0) and states[-1]["task_s"] == times[-1]
    # 16 s of task at 5x: 3.2 s of wall time at the stream's 30 Hz (>= 5 Hz of the replay's
    # own clock: >= 80)
    assert len(states) >= 16 * 5
    covered = [st["coverage"]["covered_m2"] for st in states]
    assert np.all(np.diff(covered) >= 0) and covered[-1] > covered[0]
    final = coverage_map_for(load_mission(mission_path), _track(out))
    assert states[-1]["coverage"]["fraction"] == pytest.approx(final.covered_fraction, abs=1e-4)
    # the log as far as the replay has come: the run's events up to each state's mission
    # time, and at the end all of them (the landing after the task)
    logged = [float(e.split(" ", 1)[0]) for e in summary["events"]]
    for st in states[:-1]:
        assert st["events_total"] == sum(t_e <= st["t_s"] + 1e-9 for t_e in logged)
    assert states[-1]["events_total"] == len(logged) > states[0]["events_total"]
    assert [e["text"] for e in states[-1]["events"]][-2:] == ["phase end", "phase done"]
