"""Run real PX4 SITL (or the stand-in) and its clients in a private network + mount namespace.

A :class:`Netns` is one ``unshare -n -m`` holder process (loopback up, a fresh tmpfs on /tmp
with the test's work directory bound back in place); every process of a test (PX4 instances,
``sim-bridge``, ``gcs-swarm fly``, a MAVSDK or pymavlink client) is started inside it with
``nsenter``, so PX4's fixed UDP ports and its lock files / command sockets in /tmp
(``px4_lock-I``, ``px4-sock-I``; PX4 v1.16 hard-codes /tmp and ignores TMPDIR) never collide
with another run. :meth:`Netns.close` stops every process it started by PID, whatever happened.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

ROOT = Path(__file__).parents[2]
ENV_VAR = "GCS_SWARM_PX4_SITL"

# The holder: loopback up, own /tmp (PX4 puts its lock file and socket there), the work
# directory bound back at its own path through an fd opened before /tmp was covered.
_HOLDER = r"""
set -e
W="$1"
ip link set lo up
exec 3<"$W"
mount -t tmpfs -o size=256m,mode=1777 gcs-swarm-px4-tmp /tmp
mkdir -p "$W"
mount --no-canonicalize --bind /proc/self/fd/3 "$W"
exec 3<&-
echo ready
exec sleep infinity
"""


def sitl_dir_from_env() -> Path | None:
    """The PX4 SITL folder named by $GCS_SWARM_PX4_SITL, or None when the variable is unset."""
    value = os.environ.get(ENV_VAR, "").strip()
    return Path(value) if value else None


def check_sitl_dir(path: Path) -> str | None:
    """Why ``path`` is not a usable PX4 SITL folder (start.sh, stop.sh, bin/px4), or None."""
    for name in ("start.sh", "stop.sh", "bin/px4"):
        if not (path / name).is_file():
            return f"{ENV_VAR}={path}: no {name} there"
    return None


def _module_links(sitl: Path, into: Path) -> Path | None:
    """PX4's module commands (``px4-param`` ...) are symlinks to ``px4``; a checkout that lost
    the symlinks has 3-byte files reading "px4" instead, which PX4's startup script cannot run.
    Returns a folder of proper symlinks to append to PATH (None when the build is intact)."""
    bin_dir = sitl / "bin"
    broken = [f for f in bin_dir.glob("px4-*")
              if f.is_file() and not os.access(f, os.X_OK) and f.stat().st_size <= 8
              and f.read_text(errors="replace").strip() == "px4"]
    if not broken:
        return None
    into.mkdir(parents=True, exist_ok=True)
    for f in broken:
        link = into / f.name
        if not link.exists():
            link.symlink_to(bin_dir / "px4")
    return into


class Netns:
    """One private network + mount namespace and the processes started in it (by PID)."""

    def __init__(self, work: Path) -> None:
        self.work = work.resolve()
        self.work.mkdir(parents=True, exist_ok=True)
        self.procs: list[subprocess.Popen[str]] = []
        self.px4_pids: list[int] = []
        self.px4_run_dir: Path | None = None
        self._holder = subprocess.Popen(
            ["unshare", "-n", "-m", "--propagation", "private", "bash", "-c", _HOLDER,
             "holder", str(self.work)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self._holder.stdout is not None
        line = self._holder.stdout.readline()
        if line.strip() != "ready":
            err = self._holder.stderr.read() if self._holder.stderr else ""
            self._holder.kill()
            raise RuntimeError(f"could not make a network namespace: {line}{err}")

    @property
    def pid(self) -> int:
        """PID of the holder process (``nsenter -t`` target)."""
        return self._holder.pid

    def argv(self, argv: Sequence[str], cwd: Path = ROOT) -> list[str]:
        """``argv`` prefixed to run inside the namespace in ``cwd`` (nsenter execs it: same
        PID)."""
        return ["nsenter", "-t", str(self.pid), "-n", "-m", f"--wd={cwd}", "--", *argv]

    def popen(self, argv: Sequence[str], cwd: Path = ROOT, **kw: object) -> subprocess.Popen[str]:
        """Start ``argv`` inside the namespace in ``cwd`` (text pipes for stdout/stderr unless
        given); it is killed by :meth:`close`."""
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        proc = subprocess.Popen(self.argv(argv, cwd), text=True, **kw)  # type: ignore[call-overload]
        self.procs.append(proc)
        return proc

    def python(self, *args: str, cwd: Path = ROOT, **kw: object) -> subprocess.Popen[str]:
        """This interpreter with ``args`` inside the namespace."""
        return self.popen([sys.executable, *args], cwd, **kw)

    # -- PX4 -------------------------------------------------------------------------------------
    def start_px4(self, sitl: Path, count: int, *, spacing_m: float = 0.0,
                  sysid_base: int | None = None, ready_timeout_s: float = 90.0) -> list[int]:
        """Start ``count`` PX4 instances (0..count-1) with ``sitl``/start.sh and wait until
        each printed "Ready for takeoff" (EKF has a position). Returns their PIDs."""
        run = self.work / "px4"
        self.px4_run_dir = run
        env = dict(os.environ, PX4_RUN_DIR=str(run), SPACING_M=str(spacing_m), NOLOG="1")
        links = _module_links(sitl, self.work / "px4-bin")
        if links is not None:
            env["PATH"] = f"{env.get('PATH', '')}:{links}"
        if sysid_base is not None:
            env["SYSID_BASE"] = str(sysid_base)
        subprocess.run(self.argv([str(sitl / "start.sh"), str(count)]), env=env, check=True,
                       timeout=30)
        for i in range(count):
            self.px4_pids.append(int((run / f"instance_{i}" / "px4.pid").read_text()))
        deadline = time.monotonic() + ready_timeout_s
        for i in range(count):
            log = run / f"instance_{i}" / "out.log"
            while "Ready for takeoff" not in (log.read_text(errors="replace")
                                             if log.exists() else ""):
                if not _alive(self.px4_pids[i]):
                    raise RuntimeError(f"PX4 instance {i} exited:\n{log.read_text()[-2000:]}")
                if time.monotonic() > deadline:
                    raise TimeoutError(f"PX4 instance {i} not ready:\n{log.read_text()[-2000:]}")
                time.sleep(0.2)
        return list(self.px4_pids)

    def px4_log(self, instance: int) -> str:
        """PX4's console output of ``instance``."""
        assert self.px4_run_dir is not None
        return (self.px4_run_dir / f"instance_{instance}" / "out.log").read_text(errors="replace")

    # -- teardown --------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop everything started here by PID (SIGTERM, SIGKILL after 5 s), then the holder."""
        pids = [p for p in self.px4_pids if _alive(p)]
        pids += [p.pid for p in self.procs if p.poll() is None]
        for pid in pids:
            _signal(pid, signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        for pid in pids:
            _signal(pid, signal.SIGKILL)
        for proc in self.procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(5)
        self._holder.kill()
        self._holder.wait(5)

    def __enter__(self) -> Netns:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2] not in "ZX"


def _signal(pid: int, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, sig)


def sim_bridge_argv(count: int, *extra: str, speed: float = 1.0) -> list[str]:
    """The stand-in on PX4 SITL's own ports (fine inside a private namespace)."""
    return [sys.executable, "-m", "sim_bridge", "--count", str(count), "--speed", str(speed),
            *extra]


def wait_ready_lines(proc: subprocess.Popen[str], count: int, timeout_s: float = 60.0) -> None:
    """Read ``sim-bridge`` stdout until each of ``count`` vehicles printed its ready line."""
    assert proc.stdout is not None
    ready = 0
    deadline = time.monotonic() + timeout_s
    while ready < count and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f"sim-bridge exited: {proc.stderr.read() if proc.stderr else ''}")
        ready += " ready: sysid " in line
    if ready < count:
        raise TimeoutError("sim-bridge not ready")




def fly_argv(mission: Path, out: Path, urls: Sequence[str], *extra: str) -> list[str]:
    """`gcs-swarm fly MISSION --out OUT --connect URL...` with an unbuffered event log."""
    connect = [arg for url in urls for arg in ("--connect", url)]
    return [sys.executable, "-u", "-c", "import sys; from gcs_swarm.cli import main; "
            "sys.exit(main())", "fly", str(mission), "--out", str(out), *connect, *extra]


def px4_urls(count: int) -> list[str]:
    """The coordinator side of PX4 SITL's API links of instances 0..count-1."""
    return [f"udpin://0.0.0.0:{14540 + min(i, 9)}" for i in range(min(count, 10))]


def read_events(proc: subprocess.Popen[str], pred: Callable[[str], bool],
                timeout_s: float, lines: list[str]) -> str:
    """Read ``proc``'s stdout into ``lines`` until a line satisfies ``pred`` (returned)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip())
        if pred(line):
            return line
    raise AssertionError("not seen; output:\n" + "\n".join(lines[-40:]))
