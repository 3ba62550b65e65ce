"""The built-in simulator: ``sim-bridge`` started as a child process for one `fly` run.

`fly` without connection URLs flies simulated vehicles: this module writes the spawn file
(the mission's start positions, mission-frame ENU metres), builds the ``sim-bridge`` command
line (vehicle count, ``--origin`` = the mission origin, ``--speed K``, port bases), starts it
with ``sys.executable -m sim_bridge`` (never imported: gcs_swarm must not depend on
sim_bridge), waits for one ready line per vehicle (bounded), and stops it (SIGTERM, then
SIGKILL after a timeout) whatever happened. The child runs in its own session (process group),
so a terminal's Ctrl-C (SIGINT to the foreground group) or hang-up does not stop it under the
coordinator's feet: `fly` stops it itself once the vehicles are down. On Linux the child also
gets SIGTERM when the coordinator dies outright, so no orphaned simulator keeps running.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import ArrayLike

from gcs_swarm.mission.domain import LinkFaultRule, Origin
from gcs_swarm.processes import die_with_parent

#: PX4 SITL's default world origin (Zurich), also sim-bridge's default: lat, lon deg, alt m AMSL
PX4_DEFAULT_ORIGIN = Origin(47.397742, 8.545594, 488.0)
READY_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 5.0


class SimulatorError(RuntimeError):
    """The built-in simulator could not start, or died (message says why)."""


@dataclass(frozen=True)
class SimPorts:
    """UDP port layout of the simulator (DESIGN.md): vehicle i binds ``api_port_base + i``
    and sends to ``remote_port_base + min(i, 9)``."""

    api_port_base: int = 14580
    remote_port_base: int = 14540

    def remote_ports(self, count: int) -> list[int]:
        """The coordinator-side ports the vehicles send to (listen on all of them)."""
        return [self.remote_port_base + i for i in range(min(count, 10))]

    def listen_urls(self, count: int, host: str = "127.0.0.1") -> list[str]:
        """One ``udpin://`` URL per coordinator-side port."""
        return [f"udpin://{host}:{p}" for p in self.remote_ports(count)]


@dataclass(frozen=True)
class SimSpec:
    """What to simulate: start positions (N, 3) mission-frame ENU m, the frame's origin,
    speed-up K (inf: ``--speed max``), ports, seed, an optional signing key (64 hex
    digits), and lockstep (the simulator steps only as far as the coordinator grants)."""

    spawn_enu_m: np.ndarray
    origin: Origin
    speed: float = 1.0
    ports: SimPorts = field(default_factory=SimPorts)
    seed: int = 0
    signing_key_hex: str | None = None
    lockstep: bool = False
    links: tuple[LinkFaultRule, ...] = ()  # the mission's ``world: links:``

    @property
    def count(self) -> int:
        """Number of vehicles."""
        return int(self.spawn_enu_m.shape[0])


def write_spawn_file(path: Path, spawn_enu_m: ArrayLike) -> Path:
    """Write sim-bridge's spawn YAML (a list of [x, y, z] ENU metres) and return ``path``."""
    pts = np.asarray(spawn_enu_m, dtype=float).reshape(-1, 3)
    lines = [f"- [{x:.4f}, {y:.4f}, {z:.4f}]" for x, y, z in pts]
    path.write_text("# start positions, mission-frame ENU metres (written by gcs-swarm fly)\n"
                    + "\n".join(lines) + "\n")
    return path


def sim_command(spec: SimSpec, spawn_file: Path) -> list[str]:
    """The ``sim-bridge`` command line for ``spec``."""
    o = spec.origin
    cmd = [
        sys.executable, "-m", "sim_bridge",
        "--count", str(spec.count),
        "--speed", "max" if math.isinf(spec.speed) else repr(float(spec.speed)),
        "--spawn", str(spawn_file),
        "--origin", f"{o.lat_deg!r},{o.lon_deg!r},{o.alt_m!r}",
        "--seed", str(spec.seed),
        "--api-port-base", str(spec.ports.api_port_base),
        "--remote-port-base", str(spec.ports.remote_port_base),
    ]
    if spec.lockstep:
        cmd.append("--lockstep")
    if spec.signing_key_hex:
        cmd += ["--signing-key", spec.signing_key_hex]
    for rule in spec.links:
        cmd += ["--link", link_spec(rule)]
    return cmd


def link_spec(rule: LinkFaultRule) -> str:
    """``sim-bridge --link``'s text for one rule (exact values: repr of each float). Mission
    time is the simulator's time: both start when the simulator boots."""
    items = ([f"loss={rule.loss!r}"] if rule.gemodel is None  # (either loss or gemodel)
             else ["gemodel=" + "/".join(repr(float(v)) for v in rule.gemodel)])
    items += [f"duplicate={rule.duplicate!r}", f"delay={rule.delay_s!r}",
              f"jitter={rule.jitter_s!r}"]
    if rule.reorder:
        items.append(f"reorder={rule.reorder!r}")
    items += [f"blackhole={a!r}-{b!r}" for a, b in rule.blackholes_s]
    head = "" if rule.sys_id is None else f"{rule.sys_id}:"
    return f"{head}{rule.direction}:" + ",".join(items)


class BuiltinSimulator:
    """One ``sim-bridge`` child process. ``async with`` starts it and always stops it."""

    def __init__(self, spec: SimSpec, work_dir: Path) -> None:
        self.spec = spec
        self.work_dir = work_dir
        self.log_path = work_dir / "sim-bridge.log"
        self.ready_lines: list[str] = []
        self.proc: asyncio.subprocess.Process | None = None
        self._log: IO[str] | None = None
        self._drain: asyncio.Task[None] | None = None

    @property
    def command(self) -> list[str]:
        """The command line it runs."""
        return sim_command(self.spec, self.work_dir / "spawn.yaml")

    async def start(self, timeout_s: float = READY_TIMEOUT_S) -> list[str]:
        """Start the process and wait for one ready line per vehicle; SimulatorError if it
        exits or stays silent for ``timeout_s`` (wall seconds)."""
        self.work_dir.mkdir(parents=True, exist_ok=True)
        write_spawn_file(self.work_dir / "spawn.yaml", self.spec.spawn_enu_m)
        self._log = self.log_path.open("w")
        preexec = die_with_parent if sys.platform.startswith("linux") else None
        # its own session: signals a terminal sends to fly's process group never reach it
        self.proc = await asyncio.create_subprocess_exec(
            *self.command, stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE,
            stderr=self._log, preexec_fn=preexec, start_new_session=True)
        try:
            await asyncio.wait_for(self._read_ready(), timeout_s)
        except TimeoutError:
            await self.stop()
            raise SimulatorError(
                f"the built-in simulator printed {len(self.ready_lines)} of "
                f"{self.spec.count} ready lines within {timeout_s:g} s; see {self.log_path}"
            ) from None
        except SimulatorError:
            await self.stop()
            raise
        self._drain = asyncio.ensure_future(self._copy_rest())
        return self.ready_lines

    async def _read_ready(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        while len(self.ready_lines) < self.spec.count:
            raw = await self.proc.stdout.readline()
            if not raw:
                code = await self.proc.wait()
                raise SimulatorError(
                    f"the built-in simulator exited with status {code} before it was ready: "
                    f"{self._log_tail()}")
            line = raw.decode(errors="replace").rstrip()
            self._write_log(line)
            if " ready: sysid " in line:
                self.ready_lines.append(line)

    async def _copy_rest(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        while raw := await self.proc.stdout.readline():
            self._write_log(raw.decode(errors="replace").rstrip())

    def _write_log(self, line: str) -> None:
        if self._log is not None and not self._log.closed:
            self._log.write(line + "\n")
            self._log.flush()

    def _log_tail(self, lines: int = 3) -> str:
        if self._log is not None:
            self._log.flush()
        text = self.log_path.read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:]) if text else "(no output)"

    @property
    def running(self) -> bool:
        """The process is alive."""
        return self.proc is not None and self.proc.returncode is None

    @property
    def pid(self) -> int | None:
        """The child's process id (also its process group and session id), once started."""
        return None if self.proc is None else self.proc.pid

    async def wait_exit(self) -> int:
        """Wait until the process exits (however it ends); its exit status."""
        assert self.proc is not None
        return await self.proc.wait()

    def _signal_group(self, sig: signal.Signals) -> None:
        """``sig`` to the child's whole process group (it leads its own session)."""
        assert self.proc is not None
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, sig)

    async def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int | None:
        """SIGTERM (and SIGCONT, should it be stopped) to its process group, wait up to
        ``timeout_s`` wall seconds, then SIGKILL; returns the exit status."""
        proc = self.proc
        if proc is None:
            return None
        if proc.returncode is None:
            self._signal_group(signal.SIGTERM)
            self._signal_group(signal.SIGCONT)  # a stopped process acts on SIGTERM only then
            try:
                await asyncio.wait_for(proc.wait(), timeout_s)
            except TimeoutError:
                self._signal_group(signal.SIGKILL)
                await proc.wait()
        if self._drain is not None:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await asyncio.wait_for(self._drain, 1.0)
        if self._log is not None:
            self._log.close()
        return proc.returncode

    async def __aenter__(self) -> BuiltinSimulator:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

