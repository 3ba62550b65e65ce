"""Safe stops of `gcs-swarm fly` with the built-in simulator over UDP loopback.

Each case runs `fly` in a child process in its own session and signals its whole process
group with ``os.killpg``, as a terminal does on Ctrl-C or hang-up. The cases run concurrently
(each on its own ports) from one module fixture, so the module costs about the wall time of
its longest case (~100 s: 60 s of task at --speed 1 plus connect, take-off and join), not the
sum. Outcomes are read from what the run wrote: exit status, summary.json, fly.log and the
MAVLink traffic in flight.tlog.
"""

from __future__ import annotations

import json
import math
import os
import pty
import re
import select
import signal
import subprocess
import sys
import termios
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from test_fly_helpers import BARRIER3, ROOT, fly_args, free_port_bases, write_mission

from gcs_swarm.mavlink import dialect  # noqa: F401  (MAVLink 2 before mavutil reads a tlog)
from gcs_swarm.stopping import SENDER

pytestmark = pytest.mark.integration

MAV_CMD_NAV_LAND = 21
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_LANDED_STATE_ON_GROUND = 1
#: the acceptance bound: exit within 30 s of wall time after the signal at --speed 1
EXIT_AFTER_SIGNAL_S = 30.0
#: take-off altitudes of BARRIER3 (F(0)'s mean z = 4 m, one vehicle staggered 1 m up) and
#: PX4's MPC_LAND_SPEED 0.7 m/s below MPC_LAND_ALT2: a landing takes >= 4 / 0.7 = 5.7 s
LAND_SPEED_M_S = 0.7
TAKEOFF_Z_M = 4.0
#: "on the ground" in LOCAL_POSITION_NED z: PX4's EKF altitude after landing is off by up to
#: 0.6 m (measured on PX4 v1.16 SIH; the stand-in's estimate error, sim_bridge/autopilot/
#: estimator.py, reproduces it), against 4 m of take-off altitude
GROUND_Z_M = 1.0
INJECT_NAN_AT_TASK_S = 5.0


def _proc_stat(pid: int) -> list[str] | None:
    """Fields of /proc/PID/stat after the command name (state first), None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()


def _alive(pid: int) -> bool:
    """PID exists and is not a zombie (a zombie runs nothing and holds no port)."""
    stat = _proc_stat(pid)
    return stat is not None and stat[0] != "Z"


def processes_with(text: str) -> list[int]:
    """Live processes whose command line contains ``text``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd and _alive(int(entry.name)):
            found.append(int(entry.name))
    return found


def group_members(pgid: int) -> list[int]:
    """Live processes of process group ``pgid``."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _proc_stat(int(entry.name))
            if stat is not None and stat[0] != "Z" and int(stat[2]) == pgid:
                out.append(int(entry.name))
    return out


def wait_until(cond: Callable[[], Any], timeout_s: float, what: str,
               poll_s: float = 0.05) -> Any:
    """Poll ``cond`` until it returns something truthy; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


class PtyChild:
    """A child on a new pseudo-terminal (its session leader, the terminal's foreground
    process group), as in a terminal window: ``type`` sends keys (Ctrl-C is b"\\x03"),
    ``hang_up`` closes the window. What it shows is collected by a thread."""

    def __init__(self, argv: list[str], env: dict[str, str]) -> None:
        pid, self.master = pty.fork()
        if pid == 0:  # the child: exec at once
            # without the other cases' pty masters, or closing ours would not hang it up
            os.closerange(3, os.sysconf("SC_OPEN_MAX"))
            os.chdir(ROOT)
            os.execve(argv[0], argv, env)
        self.pid = pid
        self.returncode: int | None = None
        self._chunks: list[bytes] = []
        self._closed = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._closed.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self.master, 65536)
            except OSError:  # EIO: the child side is gone
                return
            if not data:
                return
            self._chunks.append(data)

    def type(self, keys: bytes) -> None:
        os.write(self.master, keys)

    def stop_reading(self) -> None:
        """The terminal stops reading (Ctrl-S, a hung window): the child's writes block once
        the pty's buffer is full."""
        self._closed.set()
        self._reader.join()

    def resume_reading(self) -> None:
        self._closed.clear()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def hang_up(self) -> None:
        self._closed.set()
        self._reader.join()
        os.close(self.master)

    @property
    def screen(self) -> str:
        """Everything it wrote, ANSI escapes removed."""
        raw = b"".join(self._chunks).decode(errors="replace")
        return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", raw)

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout_s: float) -> int:
        deadline = time.monotonic() + timeout_s
        while self.poll() is None:
            if time.monotonic() > deadline:
                raise subprocess.TimeoutExpired("fly", timeout_s)
            time.sleep(0.02)
        assert self.returncode is not None
        return self.returncode


@dataclass
class FlyRun:
    """One `fly` child: its output directory, exit status, what it printed, and timings."""

    out: Path
    proc: subprocess.Popen[bytes] | PtyChild
    stdout_path: Path
    stderr_path: Path
    code: int | None = None
    start_wall: float = field(default_factory=time.monotonic)
    signals_wall: list[float] = field(default_factory=list)
    exit_wall: float = math.nan
    sim_pid: int | None = None
    notes: dict[str, Any] = field(default_factory=dict)

    def log(self) -> str:
        path = self.out / "fly.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def task_s(self) -> float:
        """The task time of fly's last progress line in fly.log (-1 before the first)."""
        times = re.findall(r"task (\d+\.\d) s: phase run", self.log())
        return float(times[-1]) if times else -1.0

    def signal(self, sig: signal.Signals) -> None:
        """``sig`` to the child's process group (what a terminal does)."""
        self.signals_wall.append(time.monotonic())
        os.killpg(self.proc.pid, sig)

    def wait(self, timeout_s: float) -> None:
        try:
            self.code = self.proc.wait(timeout_s)
        finally:
            self.exit_wall = time.monotonic()
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)

    @property
    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    @property
    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def summary(self) -> dict[str, Any]:
        return json.loads((self.out / "summary.json").read_text())


_PORT_LOCK = threading.Lock()
_PORT_BASES: set[int] = set()


def distinct_port_bases() -> tuple[int, int]:
    """`free_port_bases` for 3 vehicles, never the same range twice in this module (the
    cases pick their ports concurrently)."""
    with _PORT_LOCK:
        while (bases := free_port_bases(3))[0] in _PORT_BASES:
            pass
        _PORT_BASES.add(bases[0])
        return bases


def start_fly(tmp: Path, name: str, *, speed: float, duration_s: float,
              prelude: str = "", mission: Path | None = None, terminal: bool = False,
              **kw: Any) -> FlyRun:
    """`run_fly` of ``mission`` (default BARRIER3) in a child in its own session
    (``prelude``: Python run first in the child, e.g. a fault injection); stdout and stderr
    go to files, or with ``terminal`` to a pseudo-terminal (`PtyChild`)."""
    case = tmp / name
    case.mkdir()
    if mission is None:
        mission = write_mission(case, BARRIER3.format(duration=duration_s))
    out = case / "out"
    args = fly_args(mission, out, speed=speed, quiet=False, sim_ports=distinct_port_bases(),
                    **kw)
    code = (f"{prelude}\nimport argparse, sys\nfrom gcs_swarm.fly import run_fly\n"
            f"sys.exit(run_fly(argparse.Namespace(**{vars(args)!r})))\n")
    stdout_path, stderr_path = case / "stdout.txt", case / "stderr.txt"
    argv = [sys.executable, "-c", code]
    if terminal:
        child = PtyChild(argv, {**os.environ, "TERM": "xterm-256color", "COLUMNS": "120"})
        return FlyRun(out, child, stdout_path, stderr_path)
    with stdout_path.open("wb") as so, stderr_path.open("wb") as se:
        proc = subprocess.Popen(argv, stdout=so, stderr=se, cwd=ROOT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    return FlyRun(out, proc, stdout_path, stderr_path)


def _sim_pid(run: FlyRun) -> int:
    def found() -> Any:
        return (re.search(r"built-in simulator running: pid (\d+)", run.log())
                or run.proc.poll() is not None)

    m = wait_until(found, 120, "the simulator's pid in fly.log")
    assert m is not True, f"fly exited early: {run.log()[-2000:]}"
    return int(m.group(1))


# Python's multiprocessing resource tracker (started with the re-plan worker) outlives fly by
# design: it exits when it reads end-of-file on the pipe fly held open, i.e. just after fly's
# exit (seen up to some tenths of a second on a loaded CI machine). It is given this long to go;
# anything else still in fly's process group once fly has exited is left behind.
RESOURCE_TRACKER_EXIT_S = 10.0


def _is_resource_tracker(pid: int) -> bool:
    try:
        return b"multiprocessing.resource_tracker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def _group_left_behind(pgid: int) -> list[int]:
    left = [p for p in group_members(pgid) if not _is_resource_tracker(p)]

    def trackers() -> list[int]:
        return [p for p in group_members(pgid) if _is_resource_tracker(p)]

    try:
        wait_until(lambda: not trackers(), RESOURCE_TRACKER_EXIT_S, "the resource tracker")
    except AssertionError:
        left += trackers()
    return left


def _finish(run: FlyRun, timeout_s: float) -> FlyRun:
    run.wait(timeout_s)
    run.notes["left_behind"] = {
        "simulator": [p for p in [run.sim_pid] if p is not None and _alive(p)],
        "by_command_line": processes_with(str(run.out)),
        "process_group": _group_left_behind(run.proc.pid),
    }
    return run


def case_signal_at_task_60(tmp: Path, sig: signal.Signals) -> FlyRun:
    run = start_fly(tmp, sig.name, speed=1.0, duration_s=100)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: run.task_s() >= 60.0 or run.proc.poll() is not None, 200,
               "task 60 s in fly.log")
    run.signal(sig)
    if sig is signal.SIGHUP:  # a closed terminal: the kernel's SIGHUP, then the shell's
        # (once the first was taken: two pending SIGHUPs would be delivered as one)
        wait_until(lambda: "stopping: signal SIGHUP" in run.log(), 10, "the stop in fly.log")
        run.signal(sig)
    return _finish(run, 120)


SURVEY = ROOT / "missions/examples/rectangular-plot.yaml"


def case_ctrl_c_in_a_terminal(tmp: Path) -> FlyRun:
    """A survey (its re-plan worker runs in fly's process group) in a terminal, live view on;
    Ctrl-C typed at task 10 s."""
    run = start_fly(tmp, "pty_ctrl_c", speed=2.0, duration_s=0, mission=SURVEY, terminal=True)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: run.task_s() >= 10.0 or run.proc.poll() is not None, 200,
               "task 10 s in fly.log")
    run.signals_wall.append(time.monotonic())
    assert isinstance(run.proc, PtyChild)
    run.proc.type(b"\x03")
    return _finish(run, 120)


def case_terminal_closed(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "pty_hangup", speed=2.0, duration_s=100, terminal=True)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: run.task_s() >= 10.0 or run.proc.poll() is not None, 200,
               "task 10 s in fly.log")
    run.signals_wall.append(time.monotonic())
    assert isinstance(run.proc, PtyChild)
    run.proc.hang_up()
    return _finish(run, 120)


def case_operator_keys(tmp: Path) -> FlyRun:
    """The terminal's keys, typed as an operator would: at task 10 s pause (p, y), land
    vehicle 2 (l, 2, Enter, y), resume (r, y); the task then runs to its end."""
    run = start_fly(tmp, "pty_keys", speed=2.0, duration_s=30, terminal=True)
    run.sim_pid = _sim_pid(run)
    assert isinstance(run.proc, PtyChild)
    wait_until(lambda: run.task_s() >= 10.0 or run.proc.poll() is not None, 200,
               "task 10 s in fly.log")
    for keys, logged in ((b"p", None), (b"y", "operator: task paused"),
                         (b"l2\r", None), (b"y", "vehicle 2 dropped: landed by the operator")):
        run.proc.type(keys)
        if logged is not None:
            wait_until(lambda text=logged: text in run.log() or run.proc.poll() is not None,
                       60, logged)
    run.proc.type(b"ry")
    wait_until(lambda: "operator: task resumed" in run.log() or run.proc.poll() is not None,
               60, "the resume in fly.log")
    run = _finish(run, 200)
    run.notes["lflag"] = termios.tcgetattr(run.proc.master)[3]  # the terminal as fly left it
    return run


def case_stop_during_takeoff(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "takeoff", speed=1.0, duration_s=100)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: "phase takeoff" in run.log() or run.proc.poll() is not None, 120,
               "phase takeoff")
    run.signal(signal.SIGTERM)
    return _finish(run, 120)


def case_stop_in_phase(tmp: Path, phase: str) -> FlyRun:
    """SIGINT as soon as fly.log shows ``phase`` (connect: the simulator is up)."""
    run = start_fly(tmp, f"in_{phase}", speed=1.0, duration_s=100)
    run.sim_pid = _sim_pid(run)
    marker = "waiting for 3 vehicles" if phase == "connect" else f"phase {phase}"
    wait_until(lambda: marker in run.log() or run.proc.poll() is not None, 200, marker)
    run.signal(signal.SIGINT)
    return _finish(run, 120)


def case_second_sigint(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "second", speed=1.0, duration_s=100)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: run.task_s() >= 10.0 or run.proc.poll() is not None, 200,
               "task 10 s in fly.log")
    run.signal(signal.SIGINT)
    wait_until(lambda: "stopping: signal SIGINT" in run.log() or run.proc.poll() is not None,
               10, "the stop in fly.log")
    run.signal(signal.SIGINT)
    return _finish(run, 120)


def case_frozen_simulator(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "frozen", speed=1.0, duration_s=100, stop_timeout_s=4.0)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: "phase run" in run.log() or run.proc.poll() is not None, 200,
               "phase run")
    os.kill(run.sim_pid, signal.SIGSTOP)  # the simulator hangs: its clock stops
    run.notes["sim_stopped_wall"] = time.monotonic()
    run.signal(signal.SIGINT)
    return _finish(run, 120)


def case_simulator_dies(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "simdies", speed=2.0, duration_s=100)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: "phase run" in run.log() or run.proc.poll() is not None, 200,
               "phase run")
    os.kill(run.sim_pid, signal.SIGKILL)
    run.notes["killed_wall"] = time.monotonic()
    return _finish(run, 120)


NAN_PRELUDE = f"""
import dataclasses
import numpy as np
from gcs_swarm.coordinator import loop as _loop
_real_tick = _loop.ControlLoop.tick
def _tick(self, t_s, pos_m_by_id, **kw):  # the control law's output for vehicle 2 becomes NaN
    cmd = _real_tick(self, t_s, pos_m_by_id, **kw)
    if t_s >= {INJECT_NAN_AT_TASK_S} and 2 in cmd.sys_ids:
        k = cmd.sys_ids.index(2)
        vel = cmd.vel_m_s.copy()
        vel[k] = np.nan
        cmd = dataclasses.replace(cmd, vel_m_s=vel)
    return cmd
_loop.ControlLoop.tick = _tick
"""


def case_nan_command(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "nan", speed=2.0, duration_s=20, prelude=NAN_PRELUDE)
    run.sim_pid = _sim_pid(run)
    return _finish(run, 300)


def case_terminal_not_reading(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "pty_blocked", speed=2.0, duration_s=40, terminal=True)
    run.sim_pid = _sim_pid(run)
    wait_until(lambda: run.task_s() >= 5.0 or run.proc.poll() is not None, 200, "task 5 s")
    assert isinstance(run.proc, PtyChild)
    run.proc.stop_reading()
    # the task goes on while nobody reads the terminal (fly.log's progress lines say so)
    run.notes["flew_on"] = bool(wait_until(
        lambda: run.task_s() >= 30.0 or run.proc.poll() is not None, 120, "task 30 s"))
    run.proc.resume_reading()
    return _finish(run, 120)


APP_BUG_PRELUDE = """
from gcs_swarm.coordinator.session import CoordinatorSession
_real_tick = CoordinatorSession.tick
def _tick(self, now_s):  # a bug outside the session's own containment: tick itself raises
    if self.phases.task_time_s(now_s) >= 3.0:
        raise RuntimeError("injected bug in the app's tick")
    return _real_tick(self, now_s)
CoordinatorSession.tick = _tick
"""


def case_app_bug(tmp: Path) -> FlyRun:
    run = start_fly(tmp, "appbug", speed=2.0, duration_s=40, prelude=APP_BUG_PRELUDE)
    run.sim_pid = _sim_pid(run)
    return _finish(run, 300)


CASES: dict[str, Callable[[Path], FlyRun]] = {
    "SIGINT": lambda tmp: case_signal_at_task_60(tmp, signal.SIGINT),
    "SIGTERM": lambda tmp: case_signal_at_task_60(tmp, signal.SIGTERM),
    "SIGHUP": lambda tmp: case_signal_at_task_60(tmp, signal.SIGHUP),
    "takeoff": case_stop_during_takeoff,
    "in_connect": lambda tmp: case_stop_in_phase(tmp, "connect"),
    "in_join": lambda tmp: case_stop_in_phase(tmp, "join"),
    "second": case_second_sigint,
    "frozen": case_frozen_simulator,
    "nan": case_nan_command,
    "simdies": case_simulator_dies,
    "pty_ctrl_c": case_ctrl_c_in_a_terminal,
    "pty_hangup": case_terminal_closed,
    "pty_blocked": case_terminal_not_reading,
    "pty_keys": case_operator_keys,
    "appbug": case_app_bug,
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Future[FlyRun]]:
    """Every case started at once, each in a thread driving its own `fly` child."""
    tmp = tmp_path_factory.mktemp("safe_stop")
    pool = ThreadPoolExecutor(max_workers=len(CASES))
    futures = {name: pool.submit(case, tmp) for name, case in CASES.items()}
    yield futures
    pool.shutdown(wait=True)
    for name, fut in futures.items():  # shown with -s: what each case costs
        if fut.done() and fut.exception() is None:
            run = fut.result()
            after = (f", exit {run.exit_wall - run.signals_wall[0]:.1f} s after the first "
                     "signal" if run.signals_wall else "")
            print(f"safe-stop case {name}: {run.exit_wall - run.start_wall:.1f} s wall{after}")


@dataclass
class TlogVehicle:
    """What flight.tlog shows of one vehicle: its last HEARTBEAT base_mode and landed state,
    its NED z (m; up is negative) over time (its boot s), and the commands the GCS sent it."""

    base_mode: int | None = None
    landed_state: int | None = None
    z_m: list[tuple[float, float]] = field(default_factory=list)
    commands: list[int] = field(default_factory=list)  # COMMAND_LONG ids
    setpoints: list[tuple[float, ...]] = field(default_factory=list)  # (x, y, z, vx, vy, vz)


def read_tlog(path: Path) -> dict[int, TlogVehicle]:
    vehicles: dict[int, TlogVehicle] = defaultdict(TlogVehicle)
    log = mavutil.mavlink_connection(str(path))
    try:
        while (m := log.recv_match()) is not None:
            kind, src = m.get_type(), m.get_srcSystem()
            if kind == "HEARTBEAT" and m.get_srcComponent() == 1 and src != 245:
                vehicles[src].base_mode = m.base_mode
            elif kind == "EXTENDED_SYS_STATE":
                vehicles[src].landed_state = m.landed_state
            elif kind == "LOCAL_POSITION_NED":
                vehicles[src].z_m.append((m.time_boot_ms / 1000.0, m.z))
            elif kind == "COMMAND_LONG" and src == 245:
                vehicles[m.target_system].commands.append(m.command)
            elif kind == "SET_POSITION_TARGET_LOCAL_NED" and src == 245:
                vehicles[m.target_system].setpoints.append((m.x, m.y, m.z, m.vx, m.vy, m.vz))
    finally:
        log.close()
    return dict(vehicles)


def assert_down_and_disarmed(tlog: dict[int, TlogVehicle], sys_ids: list[int]) -> None:
    for sid in sys_ids:
        v = tlog[sid]
        assert v.base_mode is not None and not v.base_mode & MAV_MODE_FLAG_SAFETY_ARMED, sid
        assert v.landed_state == MAV_LANDED_STATE_ON_GROUND, (sid, v.landed_state)
        assert abs(v.z_m[-1][1]) < GROUND_Z_M, (sid, v.z_m[-1])


def assert_nothing_left_behind(run: FlyRun) -> None:
    assert run.sim_pid is not None
    left = run.notes["left_behind"]
    assert left == {"simulator": [], "by_command_line": [], "process_group": []}, left


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_signal_at_task_60_lands_every_vehicle_writes_outputs_and_exits_1(
        runs: dict[str, Future[FlyRun]], sig: str) -> None:
    run = runs[sig].result(timeout=600)
    stop_wall = run.signals_wall[0]
    assert run.code == 1, run.stderr
    assert run.exit_wall - stop_wall <= EXIT_AFTER_SIGNAL_S
    summary = run.summary()
    stop = summary["stop"]
    # a repeated SIGHUP (the shell's after the kernel's) does not skip the wait
    assert stop["signals"] == ([sig] * 2 if sig == "SIGHUP" else [sig])
    # the signal came at task 60 s (fly.log's progress line) and was acted on within a poll
    assert 60.0 <= stop["task_time_s"] <= 61.0
    assert {sid: s["state"] for sid, s in stop["vehicles"].items()} == {
        "1": "landed", "2": "landed", "3": "landed"}
    assert not stop["wait_skipped"] and not stop["wait_timed_out"]
    assert summary["completed"] is False and summary["exit_code"] == 1
    message = stop["message"]
    sender = SENDER[signal.Signals[sig]]
    assert re.fullmatch(rf"stopped by {re.escape(sender)} at task 6[01] s: 3 vehicles landed",
                        message), message
    assert message in run.stderr and message in run.log()
    assert any(message in e for e in summary["events"])
    assert "Traceback" not in run.stderr + run.stdout
    # every output: the trajectory up to the stop, the plots, the tlog
    data = np.loadtxt(run.out / "trajectory.csv", delimiter=",", skiprows=1)
    assert set(data[:, 1].astype(int)) == {1, 2, 3}
    assert 59.0 <= data[:, 0].max() <= 61.5
    assert (run.out / "trajectories_3d.png").stat().st_size > 0
    tlog = read_tlog(run.out / "flight.tlog")
    for sid in (1, 2, 3):
        v = tlog[sid]
        assert MAV_CMD_NAV_LAND in v.commands, sid  # the end action went out...
        assert min(z for _, z in v.z_m) < -(TAKEOFF_Z_M - 1.0), sid  # ...to a flying vehicle
    assert_down_and_disarmed(tlog, [1, 2, 3])
    assert_nothing_left_behind(run)


def test_stop_during_takeoff_leaves_every_vehicle_disarmed_on_the_ground(
        runs: dict[str, Future[FlyRun]]) -> None:
    run = runs["takeoff"].result(timeout=600)
    assert run.code == 1, run.stderr
    assert run.exit_wall - run.signals_wall[0] <= EXIT_AFTER_SIGNAL_S
    stop = run.summary()["stop"]
    assert stop["phase"] == "takeoff" and stop["signals"] == ["SIGTERM"]
    assert "stopped by SIGTERM in phase takeoff" in stop["message"]
    assert {s["state"] for s in stop["vehicles"].values()} == {"landed"}
    assert_down_and_disarmed(read_tlog(run.out / "flight.tlog"), [1, 2, 3])
    assert_nothing_left_behind(run)


@pytest.mark.parametrize("phase", ["connect", "join"])
def test_ctrl_c_in_phase_ends_with_every_vehicle_down_and_the_outputs(
        runs: dict[str, Future[FlyRun]], phase: str) -> None:
    run = runs[f"in_{phase}"].result(timeout=600)
    assert run.code == 1, run.stderr
    assert run.exit_wall - run.signals_wall[0] <= EXIT_AFTER_SIGNAL_S
    summary = run.summary()
    stop = summary["stop"]
    assert stop["phase"] == phase and stop["signals"] == ["SIGINT"]
    assert stop["message"].startswith(f"stopped by the operator (SIGINT) in phase {phase} ")
    assert stop["message"] in run.stderr and "Traceback" not in run.stderr
    # in connect nothing flew yet: "on the ground" (or nobody heard yet); in join: landed
    states = {s["state"] for s in stop["vehicles"].values()}
    assert states <= ({"on the ground"} if phase == "connect" else {"landed"}), stop
    assert phase == "connect" or len(stop["vehicles"]) == 3
    assert (run.out / "trajectory.csv").exists()
    if phase == "join":
        assert_down_and_disarmed(read_tlog(run.out / "flight.tlog"), [1, 2, 3])
    assert_nothing_left_behind(run)


def test_second_sigint_skips_the_wait_and_still_writes_outputs(
        runs: dict[str, Future[FlyRun]]) -> None:
    run = runs["second"].result(timeout=600)
    assert run.code == 1, run.stderr
    summary = run.summary()
    stop = summary["stop"]
    assert stop["signals"] == ["SIGINT", "SIGINT"] and stop["wait_skipped"]
    # the wait ended within a second of the first signal (one control tick to send the end
    # commands, then SKIP_TICK_WAIT_S at most), while landing from the take-off altitude
    # takes >= TAKEOFF_Z_M / LAND_SPEED_M_S: the vehicles were left in the air
    assert stop["wait_wall_s"] < 1.5 < TAKEOFF_Z_M / LAND_SPEED_M_S
    assert stop["vehicles_airborne"], stop
    assert "a second SIGINT skipped the wait for the end action" in stop["message"]
    # the land commands went out and were accepted (a loopback round trip, well within the
    # tick and the poll before the second signal): the vehicles land without fly
    assert "still airborne" in stop["message"]
    assert "land accepted, landing on its own" in stop["message"]
    assert stop["message"] in run.stderr
    # prompt: the outputs, then gone (their plots are most of it)
    assert run.exit_wall - run.signals_wall[1] <= 15.0
    assert (run.out / "trajectory.csv").exists() and (run.out / "trajectories_3d.png").exists()
    tlog = read_tlog(run.out / "flight.tlog")
    for sid in (1, 2, 3):  # the end command went out before fly left
        assert MAV_CMD_NAV_LAND in tlog[sid].commands, sid
    assert_nothing_left_behind(run)


def test_frozen_simulator_cannot_hang_the_stop(runs: dict[str, Future[FlyRun]]) -> None:
    """SIGSTOPped simulator: the mission clock freezes, so the end action can never finish;
    the wait is bounded in wall time (stop_timeout_s = 4 s) and the simulator still goes."""
    run = runs["frozen"].result(timeout=600)
    assert run.code == 1, run.stderr
    stop = run.summary()["stop"]
    assert stop["wait_timed_out"]
    assert 4.0 <= stop["wait_wall_s"] <= 4.0 + 1.0  # + one supervisor poll and the cancel
    assert "the end action did not finish within 4 s" in stop["message"]
    assert "3 vehicles still airborne" in stop["message"]
    assert run.exit_wall - run.signals_wall[0] <= EXIT_AFTER_SIGNAL_S
    assert_nothing_left_behind(run)


def test_nan_command_for_one_vehicle_lands_it_and_the_others_finish(
        runs: dict[str, Future[FlyRun]]) -> None:
    run = runs["nan"].result(timeout=600)
    summary = run.summary()
    assert run.code == 0, run.stderr + "\n".join(summary["events"])
    assert summary["completed"] is True and summary["vehicles_dropped"] == [2]
    # the log file has it once, with the vehicle and the values; the terminal one line
    detail = [ln for ln in run.log().splitlines() if "vehicle 2: non-finite setpoint" in ln]
    assert len(detail) == 1 and " ERROR " in detail[0] and "velocity [nan" in detail[0], detail
    assert len([ln for ln in run.stdout.splitlines() if "vehicle 2: control fault" in ln]) == 1
    assert "Traceback" not in run.stderr + run.stdout
    tlog = read_tlog(run.out / "flight.tlog")
    # nothing non-finite ever went out, to anyone
    for sid in (1, 2, 3):
        assert tlog[sid].setpoints and np.isfinite(np.array(tlog[sid].setpoints)).all(), sid
    assert MAV_CMD_NAV_LAND in tlog[2].commands
    assert_down_and_disarmed(tlog, [1, 2, 3])
    # vehicle 2 left the task at the injection; 1 and 3 flew it to the end (20 s)
    data = np.loadtxt(run.out / "trajectory.csv", delimiter=",", skiprows=1)
    last_t = {sid: data[data[:, 1] == sid, 0].max() for sid in (1, 2, 3)}
    assert last_t[2] <= INJECT_NAN_AT_TASK_S + 0.5
    assert last_t[1] >= 19.5 and last_t[3] >= 19.5
    assert_nothing_left_behind(run)


def test_simulator_that_dies_ends_the_run_at_once_with_outputs(
        runs: dict[str, Future[FlyRun]]) -> None:
    """The built-in simulator killed mid-run: its clock stops with it, so nothing would ever
    time out in mission time; fly notices the process exit and ends without waiting."""
    run = runs["simdies"].result(timeout=600)
    assert run.code == 1, run.stderr
    stop = run.summary()["stop"]
    assert stop["simulator_exit"] == -signal.SIGKILL and stop["signals"] == []
    assert re.fullmatch(r"the built-in simulator exited unexpectedly \(status -9\) at task "
                        r"\d+ s; its vehicles are gone", stop["message"]), stop["message"]
    assert stop["message"] in run.stderr and "Traceback" not in run.stderr
    # one supervisor poll and a tick, then the outputs: no end-action wait
    assert stop["wait_wall_s"] < 1.5
    assert run.exit_wall - run.notes["killed_wall"] <= EXIT_AFTER_SIGNAL_S
    assert (run.out / "trajectory.csv").exists() and (run.out / "trajectories_3d.png").exists()
    assert_nothing_left_behind(run)


def test_ctrl_c_typed_in_a_terminal_stops_a_survey_cleanly(
        runs: dict[str, Future[FlyRun]]) -> None:
    """The terminal's own SIGINT reaches fly and the survey's re-plan worker (one process
    group) but not the simulator: the vehicles land, no traceback appears on the screen."""
    run = runs["pty_ctrl_c"].result(timeout=600)
    assert isinstance(run.proc, PtyChild)
    screen = run.proc.screen
    assert run.code == 1, screen[-3000:]
    stop = run.summary()["stop"]
    assert stop["signals"] == ["SIGINT"] and stop["phase"] == "run"
    assert {s["state"] for s in stop["vehicles"].values()} == {"landed"}
    assert stop["message"] in screen
    assert "Traceback" not in screen and "KeyboardInterrupt" not in screen
    assert run.exit_wall - run.signals_wall[0] <= EXIT_AFTER_SIGNAL_S
    assert_down_and_disarmed(read_tlog(run.out / "flight.tlog"), [1, 2, 3])
    assert_nothing_left_behind(run)  # the re-plan worker too: it is in fly's process group


def test_operator_keys_pause_land_one_vehicle_and_resume(
        runs: dict[str, Future[FlyRun]]) -> None:
    """Keys typed in the terminal are operator commands: paused, vehicle 2 landed (and
    disarmed, not counted lost), resumed, the task completed by vehicles 1 and 3; the
    terminal is left as it was (line mode and echo back on)."""
    run = runs["pty_keys"].result(timeout=600)
    assert isinstance(run.proc, PtyChild)
    screen = run.proc.screen
    assert run.code == 0, screen[-3000:]
    summary = run.summary()
    assert summary["completed"] is True and summary["vehicles_lost"] == []
    assert summary["vehicles_released"] == [2]
    events = "\n".join(summary["events"])
    assert "operator: task paused at task" in events
    assert "operator: task resumed at task" in events
    tlog = read_tlog(run.out / "flight.tlog")
    assert MAV_CMD_NAV_LAND in tlog[2].commands  # through the coordinator's command path
    assert_down_and_disarmed(tlog, [1, 2, 3])  # 2 by the operator, 1 and 3 at the end
    lflag = run.notes["lflag"]
    assert lflag & termios.ICANON and lflag & termios.ECHO
    assert "Traceback" not in screen
    assert_nothing_left_behind(run)


def test_closed_terminal_lands_every_vehicle_and_writes_outputs(
        runs: dict[str, Future[FlyRun]]) -> None:
    """The window closes: SIGHUP, and every write to the terminal fails from then on."""
    run = runs["pty_hangup"].result(timeout=600)
    assert run.code == 1
    summary = run.summary()
    stop = summary["stop"]
    assert stop["signals"][0] == "SIGHUP" and not stop["wait_skipped"]
    assert re.fullmatch(r"stopped by the terminal closing \(SIGHUP\) at task 1\d s: "
                        r"3 vehicles landed", stop["message"]), stop["message"]
    assert (run.out / "trajectories_3d.png").stat().st_size > 0
    assert "Traceback" not in run.log()
    assert_down_and_disarmed(read_tlog(run.out / "flight.tlog"), [1, 2, 3])
    assert_nothing_left_behind(run)


def test_a_terminal_that_stops_reading_does_not_hold_up_the_control_loop(
        runs: dict[str, Future[FlyRun]]) -> None:
    """25 s of task (12.5 s wall at --speed 2) with nobody reading the live view: writes to
    the terminal block, the control loop must not (before the view wrote from its own
    threads, this lost every vehicle to its offboard-loss failsafe within seconds)."""
    run = runs["pty_blocked"].result(timeout=600)
    summary = run.summary()
    assert run.code == 0, "\n".join(summary["events"])
    assert summary["completed"] and summary["vehicles_dropped"] == []
    assert_down_and_disarmed(read_tlog(run.out / "flight.tlog"), [1, 2, 3])
    assert_nothing_left_behind(run)


def test_an_exception_escaping_the_app_still_writes_the_outputs(
        runs: dict[str, Future[FlyRun]]) -> None:
    """The control loop itself dies: no traceback on the terminal, one error line saying
    where the vehicles were left, the traceback in fly.log, every output, exit 1."""
    run = runs["appbug"].result(timeout=600)
    assert run.code == 1
    error_lines = [ln for ln in run.stderr.splitlines() if ln.startswith("error:")]
    assert len(error_lines) == 1, run.stderr
    assert re.match(r"error: internal error \(RuntimeError: injected bug in the app's tick\): "
                    r"3 vehicles still airborne \(1: offboard, its offboard-loss failsafe takes "
                    r"over", error_lines[0]), error_lines[0]
    assert "Traceback" not in run.stderr + run.stdout
    log = run.log()
    assert "Traceback" in log and "injected bug in the app's tick" in log
    summary = run.summary()
    assert any("internal error (RuntimeError" in e for e in summary["events"])
    assert (run.out / "trajectory.csv").exists() and (run.out / "trajectories_3d.png").exists()
    assert_nothing_left_behind(run)
