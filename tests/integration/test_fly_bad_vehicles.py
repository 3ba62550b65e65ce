"""Bad vehicles over UDP: one that refuses to arm (the built-in simulator with an emergency
battery, and a PX4 double that answers arm with TEMPORARILY_REJECTED while claiming to be
armable), one that never sends a position. Each ends with a clear message naming the vehicle
and why, DESIGN.md's exit code within a bounded time, and nothing left armed."""

from __future__ import annotations

import argparse
import socket
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from test_fly_helpers import (
    BARRIER3,
    free_port_bases,
    read_summary,
    sim_bridge_child,
    stop,
    write_mission,
)

from gcs_swarm.fly import run_fly
from gcs_swarm.mission.domain import Origin

sys.path.insert(0, str(Path(__file__).parents[1] / "coordinator"))
from fake_px4 import FakePx4, spawn_origin

pytestmark = pytest.mark.integration

ORIGIN = Origin(47.397742, 8.545594, 488.0)
START_ENU = [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 3.0, 0.0)]  # BARRIER3's
WALL_LIMIT_S = 60.0


def _args(mission: Path, out: Path, connect: list[str], **kw) -> argparse.Namespace:
    base = {"mission": str(mission), "out": str(out), "connect": connect, "speed": 1.0,
            "signing_key": None, "quiet": True, "connect_timeout_s": 3.0}
    base.update(kw)
    return argparse.Namespace(**base)


class NoPositionPx4(FakePx4):
    """Heartbeats, origin, home and status, but never LOCAL_POSITION_NED (no estimate)."""

    def step(self, now_s: float, dt: float) -> list[bytes]:
        return [raw for raw in super().step(now_s, dt) if raw[7:10] != b"\x20\x00\x00"]


class FakeFleetOverUdp:
    """PX4 doubles behind one real UDP socket, stepped at 50 Hz on the monotonic clock (their
    own simulated time), sending to the coordinator's udpin port and answering its packets."""

    def __init__(self, fakes: list[FakePx4], coordinator_port: int) -> None:
        self.fakes = fakes
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.to = ("127.0.0.1", coordinator_port)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-px4-fleet", daemon=True)

    def __enter__(self) -> FakeFleetOverUdp:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.sock.close()

    def _run(self) -> None:
        t0 = time.monotonic()
        next_step = 0.0
        while not self._stop.is_set():
            now = time.monotonic() - t0
            if now >= next_step:
                next_step = now + 0.02
                for fake in self.fakes:
                    for raw in fake.step(now, 0.02):
                        self.sock.sendto(raw, self.to)
            try:
                data = self.sock.recv(65535)
            except (TimeoutError, OSError):
                continue
            for fake in self.fakes:
                for raw in fake.receive(data, now):
                    self.sock.sendto(raw, self.to)


def _fakes(refuse_arm_id: int | None = None, no_position_id: int | None = None
           ) -> list[FakePx4]:
    out = []
    for sid, enu in enumerate(START_ENU, start=1):
        cls = NoPositionPx4 if sid == no_position_id else FakePx4
        out.append(cls(sid, spawn_origin(ORIGIN, enu), refuse_arm=sid == refuse_arm_id))
    return out


def _fly_against_fakes(tmp_path: Path, **fake_kw: int) -> tuple[list, int]:
    """Fly a 3-vehicle barrier against fake PX4s on one real UDP port; bounded wall time."""
    mission = write_mission(tmp_path, BARRIER3.format(duration=5))
    port = free_port_bases(1)[1]
    fakes = _fakes(**fake_kw)
    t0 = time.monotonic()
    with FakeFleetOverUdp(fakes, port):
        code = run_fly(_args(mission, tmp_path / "out", [f"udpin://127.0.0.1:{port}"]))
    assert time.monotonic() - t0 < WALL_LIMIT_S
    return fakes, code


def test_vehicle_refusing_to_arm_aborts_and_disarms_the_others(tmp_path, capsys) -> None:
    fakes, code = _fly_against_fakes(tmp_path, refuse_arm_id=2)
    assert code == 1
    err = capsys.readouterr().err
    assert "arm: 2 vehicles left, quorum 3" in err and "Traceback" not in err
    events = read_summary(tmp_path / "out")["events"]
    assert any("vehicle 2 dropped: refused to arm (temporarily_rejected)" in e for e in events)
    # 1 and 3 had armed: the abort disarmed them on the ground; 2 never armed
    assert [f.armed for f in fakes] == [False, False, False]
    assert any(m.get_type() == "COMMAND_LONG" and m.command == 400 and m.param1 == 0.0
               for m in fakes[0].received)


def test_vehicle_without_a_position_is_named_after_the_connect_timeout(tmp_path, capsys) -> None:
    fakes, code = _fly_against_fakes(tmp_path, no_position_id=3)
    assert code == 1
    err = capsys.readouterr().err
    assert ("only 2 of 3 vehicles ready within 3 s (quorum 3): heard [1, 2, 3], "
            "no position from [3]") in err
    assert "Traceback" not in err
    assert not any(f.armed for f in fakes)
    assert not any(m.get_type() == "COMMAND_LONG" and m.command == 400
                   for f in fakes for m in f.received)  # never asked to arm


def test_simulated_vehicle_with_an_emergency_battery_is_refused_before_arming(tmp_path,
                                                                             capsys) -> None:
    """The built-in simulator's vehicle 2 has 4 % battery (PX4 denies arming below its
    emergency level and clears the SYS_STATUS pre-arm bit): preflight names it, the quorum of 3
    fails, exit 1, no vehicle was ever armed."""
    mission = write_mission(tmp_path, BARRIER3.format(duration=5))
    ports = free_port_bases(3)
    sim = sim_bridge_child(3, 5.0, ports, "--fail", "2:battery=4%@0s")
    out = tmp_path / "out"
    t0 = time.monotonic()
    try:
        urls = [f"udpin://127.0.0.1:{ports[1] + i}" for i in range(3)]
        code = run_fly(_args(mission, out, urls, speed=5.0, connect_timeout_s=10.0))
    finally:
        stop(sim)
    assert time.monotonic() - t0 < WALL_LIMIT_S
    assert code == 1
    err = capsys.readouterr().err
    assert "preflight: 2 vehicles left, quorum 3" in err and "Traceback" not in err
    events = read_summary(out)["events"]
    dropped = next(e for e in events if "vehicle 2 dropped" in e)
    assert "pre-arm checks failing" in dropped and "battery 4 %" in dropped
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    while (m := log.recv_match(type=["HEARTBEAT", "COMMAND_LONG"])) is not None:
        if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            assert not m.base_mode & 128, "a vehicle armed"
        if m.get_type() == "COMMAND_LONG":
            assert m.command != 400 or m.param1 != 1.0, "arm was requested"
