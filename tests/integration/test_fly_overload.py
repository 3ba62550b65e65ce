"""Overload: a flood of telemetry on the coordinator's socket while it flies must not stall the
loop for the vehicles (bounded work per tick): every live vehicle keeps receiving setpoints at
>= 2 Hz of mission time (asserted from flight.tlog) and the mission completes."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from pymavlink import mavutil
from test_fly_helpers import (
    BARRIER3,
    ROOT,
    fly_args,
    free_port_bases,
    read_summary,
    stop,
    write_mission,
)

from gcs_swarm.fly import run_fly

pytestmark = pytest.mark.integration

#: the built-in simulator runs in lockstep: as fast as possible, same flight as at 1x
SPEED = "max"
FLOOD_SYSID = 200
#: a child that sends LOCAL_POSITION_NED (a message the coordinator decodes) from a stranger
#: system id to the coordinator's first port: bursts of 500 packets every 10 ms (~50k/s,
#: more than the coordinator can parse), until killed
FLOODER = f"""
import socket, sys, time
from gcs_swarm.mavlink import Packer
from gcs_swarm.mavlink.dialect import mavlink2
port = int(sys.argv[1])
packer = Packer({FLOOD_SYSID}, 1)
raw = [packer.pack(mavlink2.MAVLink_local_position_ned_message(0, 1.0, 2.0, -3.0, 0, 0, 0))
       for _ in range(256)]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setblocking(False)
print("flooding", flush=True)
while True:
    for k in range(500):
        try:
            s.sendto(raw[k & 255], ("127.0.0.1", port))
        except BlockingIOError:
            pass
    time.sleep(0.01)
"""


def test_telemetry_flood_does_not_stall_setpoints(tmp_path) -> None:
    mission = write_mission(tmp_path, BARRIER3.format(duration=8))
    out = tmp_path / "out"
    ports = free_port_bases(3)
    flooder = subprocess.Popen([sys.executable, "-c", FLOODER, str(ports[1])],
                               stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert flooder.stdout is not None and flooder.stdout.readline().strip() == "flooding"
        code = run_fly(fly_args(mission, out, speed=SPEED, sim_ports=ports))
    finally:
        stop(flooder)
    summary = read_summary(out)
    events = summary["events"]
    assert code == 0, "\n".join(events)
    assert summary["vehicles_lost"] == []

    run_start = next(float(e.split()[0]) for e in events if e.endswith("phase run"))
    run_end = next(float(e.split()[0]) for e in events if e.endswith("phase end"))
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    flood = 0
    stamps: dict[int, list[float]] = {1: [], 2: [], 3: []}
    while (m := log.recv_match()) is not None:
        if m.get_srcSystem() == FLOOD_SYSID:
            flood += 1
        elif m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            t = m.time_boot_ms / 1000.0  # the coordinator's mission clock
            if run_start <= t <= run_end:
                stamps[m.target_system].append(t)
    # the flood reached the coordinator (and was parsed: the tlog has it) throughout
    assert flood > 20_000
    for sid, ts in stamps.items():
        t = np.array([run_start, *ts, run_end])
        assert np.diff(t).max() <= 0.5, (sid, np.diff(t).max())  # >= 2 Hz in every gap
