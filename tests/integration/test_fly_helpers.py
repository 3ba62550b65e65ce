"""Helpers (no tests) of the `fly` integration tests: free port ranges, missions, running `fly` in a
child process, reading a tlog and listening to simulated vehicles after the coordinator is
gone. Every wait is a condition with a wall-clock timeout."""

from __future__ import annotations

import argparse
import json
import random
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gcs_swarm.mavlink import FrameParser

ROOT = Path(__file__).parents[2]
MISSIONS = ROOT / "missions/paper"
PX4_MODE_OFFBOARD = 6 << 16
BARRIER3 = """\
name: barrier3
frame: local
duration: {duration}
vehicles:
  count: 3
  initial_positions: [[0, 0, 0], [3, 0, 0], [0, 3, 0]]
  max_speed: 2.6
  sensing_range: 2.0
  comm_range: 8.0
control:
  law: repulsive
  gains: [1.0, 1.0, 1.0]
  repulsion: {{gains: [1, 1, 1], distance: 0.5}}
  rate_hz: 20
task:
  barrier:
    polygon: [[6, 0, 2], [6, 6, 2], [6, 6, 6], [6, 0, 6]]
end_action: land
"""


def free_port_bases(count: int) -> tuple[int, int]:
    """(api_port_base, remote_port_base) with every port of both ranges free right now."""
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20000, 60000, 100)
        socks = []
        try:
            for port in [*range(base, base + count), *range(base + 50, base + 60)]:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return base, base + 50
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free ports")


def write_mission(tmp: Path, text: str, name: str = "mission.yaml") -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def fly_args(mission: Path, out: Path, **kw: Any) -> argparse.Namespace:
    base: dict[str, Any] = {"mission": str(mission), "out": str(out), "connect": None,
                            "speed": 5.0, "signing_key": None, "quiet": True}
    base.update(kw)
    return argparse.Namespace(**base)


def fly_child(args: argparse.Namespace) -> subprocess.Popen[str]:
    """`run_fly(args)` in a child process (so it can be SIGKILLed); stdout is the plain event
    log, one line per event."""
    code = ("import argparse, sys; from gcs_swarm.fly import run_fly; "
            f"sys.exit(run_fly(argparse.Namespace(**{vars(args)!r})))")
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


def sim_bridge_child(count: int, speed: float, ports: tuple[int, int],
                     *extra: str) -> subprocess.Popen[str]:
    """A separately started `sim-bridge`; returns once every ready line was printed."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim_bridge", "--count", str(count), "--speed", str(speed),
         "--api-port-base", str(ports[0]), "--remote-port-base", str(ports[1]), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout is not None
    ready = 0
    deadline = time.monotonic() + 60
    while ready < count and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"sim-bridge exited: {proc.stderr.read() if proc.stderr else ''}")
        ready += " ready: sysid " in line
    assert ready == count
    return proc


def wait_for_line(proc: subprocess.Popen[str], pred: Callable[[str], bool],
                  timeout_s: float) -> list[str]:
    """Read the child's stdout until a line satisfies ``pred``; all lines read so far."""
    assert proc.stdout is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip())
        if pred(line):
            return lines
    raise AssertionError("condition not seen; output:\n" + "\n".join(lines[-30:]))


def stop(proc: subprocess.Popen[str], timeout_s: float = 10.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Listener:
    """Plain UDP sockets on the coordinator-side ports: decoded frames per system id."""

    def __init__(self, ports: list[int]) -> None:
        self.socks = []
        for p in ports:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", p))
            s.settimeout(0.05)
            self.socks.append(s)
        self.parser = FrameParser()

    def poll(self) -> list[Any]:
        """Frames received now (each with .sys_id and .msg)."""
        out = []
        for s in self.socks:
            while True:
                try:
                    data = s.recv(65535)
                except (TimeoutError, BlockingIOError):
                    break
                out.extend(f for f in self.parser.feed_datagram(data) if f.msg is not None)
                s.settimeout(0.0)
            s.settimeout(0.05)
        return out

    def close(self) -> None:
        for s in self.socks:
            s.close()


def read_summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text())


def footprint_coverage(xy_m: Any, width_m: float, height_m: float, half_m: float = 2.0,
                       cell_m: float = 0.25) -> float:
    """Fraction of the field [0, width] x [0, height] within half_m (Chebyshev: a north-up
    square camera footprint) of some logged position xy_m (K, 2): an independent brute-force
    check of what trajectory.csv covered."""
    import numpy as np

    xs, ys = np.meshgrid(np.arange(cell_m / 2, width_m, cell_m),
                         np.arange(cell_m / 2, height_m, cell_m))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    pts = np.asarray(xy_m, dtype=float)
    covered = np.zeros(len(grid), dtype=bool)
    for chunk in np.array_split(pts, max(1, len(pts) // 2000)):
        d = np.abs(grid[:, None, :] - chunk[None, :, :]).max(axis=2)
        covered |= (d <= half_m).any(axis=1)
    return float(covered.mean())


def spawn_file(tmp: Path) -> str:
    """The crop field's start positions, for the external simulator."""
    from gcs_swarm.mission.loader import load_mission
    from gcs_swarm.vehicles.simulator import write_spawn_file

    m = load_mission(MISSIONS / "sitl-crop-field.yaml")
    return str(write_spawn_file(tmp / "spawn.yaml", m.vehicles.initial_positions_m))
