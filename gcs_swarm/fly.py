"""`gcs-swarm fly`: the asyncio adapter around the sans-IO `CoordinatorSession`.

One TaskGroup owns the control loop and the GCS heartbeat; links deliver frames from their
event-loop callbacks. Time is a `MissionClock` (monotonic wall time x speed-up), so under a
simulator running ``--speed K`` the coordinator runs on the same scaled time.

Status (unfinished, see the report of issue 4): flies vehicles reached with ``--connect``
URLs; starting the built-in simulator when no URL is given is not wired yet; the live
terminal view and plots are not written yet.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import json
import signal
import sys
import time
from collections.abc import Hashable
from dataclasses import dataclass
from pathlib import Path

from gcs_swarm.coordinator.phases import PhaseConfig
from gcs_swarm.coordinator.session import GCS_COMPONENT_ID, GCS_SYSTEM_ID, CoordinatorSession
from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED, MissionError
from gcs_swarm.mavlink import Frame, Link, LinkError, Packer, SigningKey, TlogWriter, make_link
from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.vehicles.proxy import CONSUMED_MESSAGE_IDS, HEARTBEAT

COMMAND_ACK, PARAM_VALUE = 77, 22
WANTED_IDS = CONSUMED_MESSAGE_IDS | {COMMAND_ACK, PARAM_VALUE}
#: telemetry streams requested from each vehicle (message id -> rate Hz)
STREAM_RATES_HZ = {32: 30.0, 1: 2.0, 245: 2.0, 30: 10.0, 242: 0.5, 49: 0.5}
MAV_CMD_SET_MESSAGE_INTERVAL = 511
NAN = float("nan")


@dataclass
class MissionClock:
    """Mission seconds = monotonic wall seconds since start x ``speed`` (the simulator's K)."""

    speed: float = 1.0
    _t0: float = 0.0

    def start(self) -> None:
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speed

    def wall_s(self, mission_s: float) -> float:
        """Wall seconds a span of mission seconds takes."""
        return mission_s / self.speed


class FlyApp:
    """Links, clock, tlog and the session of one `fly` run."""

    def __init__(self, session: CoordinatorSession, urls: list[str], clock: MissionClock,
                 tlog: TlogWriter | None, signing_key: SigningKey | None) -> None:
        self.session = session
        self.clock = clock
        self.tlog = tlog
        self.links: list[Link] = [
            make_link(url, self._frame_handler(i), wanted_ids=WANTED_IDS,
                      signing_key=signing_key, tlog=tlog)
            for i, url in enumerate(urls)
        ]
        self.packer = Packer(GCS_SYSTEM_ID, GCS_COMPONENT_ID, signing_key=signing_key)
        self.route: dict[int, Link] = {}
        self._streams_requested: set[int] = set()

    def _frame_handler(self, index: int):  # type: ignore[no-untyped-def]
        def on_frame(frame: Frame) -> None:
            if frame.msg is None:
                return
            link = self.links[index]
            source: Hashable = (index, getattr(link, "peers", {}).get(frame.sys_id))
            if frame.msg_id == HEARTBEAT and frame.comp_id == 1:
                self.route.setdefault(frame.sys_id, link)
            self.session.handle(frame.msg, self.clock.now_s(), source)
        return on_frame

    def _send(self, sys_id: int, msg: mavlink2.MAVLink_message) -> None:
        link = self.route.get(sys_id)
        if link is not None:
            link.send(self.packer.pack(msg), sys_id)

    def _request_streams(self, now_s: float) -> None:
        """SET_MESSAGE_INTERVAL for the streams the coordinator uses, once per vehicle.

        Sent without ACK tracking: COMMAND_ACK carries only the command id, so several
        outstanding 511s could not be told apart by the command sender.
        """
        for sid, v in self.session.fleet.vehicles.items():
            if sid in self._streams_requested or not v.connected:
                continue
            self._streams_requested.add(sid)
            for msg_id, rate in STREAM_RATES_HZ.items():
                self._send(sid, mavlink2.MAVLink_command_long_message(
                    sid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id), 1e6 / rate,
                    NAN, NAN, NAN, NAN, 0.0))

    async def run(self, stop: asyncio.Event) -> int:
        for link in self.links:
            await link.open()
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self._heartbeat(stop))
                tg.create_task(self._control(stop))
        finally:
            for link in self.links:
                await link.close()
        code = self.session.phases.exit_code
        return EXIT_NOT_COMPLETED if code is None else code

    async def _heartbeat(self, stop: asyncio.Event) -> None:
        hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)  # GCS, AUTOPILOT_INVALID
        while not self.session.finished:
            raw = self.packer.pack(hb)
            for link in self.links:
                link.send(raw)
            await asyncio.sleep(self.clock.wall_s(1.0))

    async def _control(self, stop: asyncio.Event) -> None:
        dt = 1.0 / self.session.mission.control.rate_hz
        next_s = self.clock.now_s()
        while not self.session.finished:
            now = self.clock.now_s()
            if stop.is_set():
                self.session.stop(now, "operator stop")
            self._request_streams(now)
            for sid, msg in self.session.tick(now):
                self._send(sid, msg)
            next_s += dt
            delay = self.clock.wall_s(next_s - self.clock.now_s())
            if delay < 0:  # overloaded: skip missed ticks rather than bursting
                next_s = self.clock.now_s()
            await asyncio.sleep(max(delay, 0.0))


def write_fly_outputs(out: Path, session: CoordinatorSession) -> None:
    """trajectory.csv (telemetry, mission frame) and summary.json of a run."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / "trajectory.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "vehicle", "x", "y", "z", "vx", "vy", "vz"])
        for r in session.stats.rows:
            w.writerow([f"{r.t_s:.3f}", r.sys_id, *(f"{v:.4f}" for v in r.pos_m),
                        *(f"{v:.4f}" for v in r.vel_m_s)])
    ph = session.phases
    last = session.stats.last_command
    summary = {
        "mission": session.mission.name,
        "vehicles": session.mission.vehicles.count,
        "completed": ph.completed and ph.exit_code == 0,
        "duration_s": ph.task_time_s(ph.phase_since_s),
        "vehicles_lost": ph.lost_ids,
        "final_cvt_error_m": None if last is None else last.cvt_error_m(),
        "events": [f"{e.t_s:.2f} {e.phase.value} {e.level}: {e.text}" for e in ph.events],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))


def run_fly(args: argparse.Namespace) -> int:
    """`gcs-swarm fly MISSION [--out DIR] [--connect URL ...] [--speed K] [--signing-key HEX]
    [--quiet]`; returns DESIGN.md's exit code."""
    err = sys.stderr
    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        err.write(f"error: {exc}\n")
        return EXIT_BAD_INPUT
    urls = list(getattr(args, "connect", None) or mission.connections)
    if not urls:
        err.write("error: no --connect URL and no connections in the mission: starting the "
                  "built-in simulator from fly is not implemented yet; run `sim-bridge` and "
                  "pass --connect udpin://0.0.0.0:14540\n")
        return EXIT_BAD_INPUT
    key = None
    try:
        if getattr(args, "signing_key", None):
            key = SigningKey.from_hex(args.signing_key)
        speed = float(getattr(args, "speed", 1.0) or 1.0)
        if speed <= 0:
            raise ValueError("--speed must be positive")
        out = Path(getattr(args, "out", None) or ".")
        out.mkdir(parents=True, exist_ok=True)
        session = CoordinatorSession(mission, config=PhaseConfig())
        clock = MissionClock(speed)
        tlog = TlogWriter(out / "flight.tlog")
        app = FlyApp(session, urls, clock, tlog, key)
    except (ValueError, OSError, NotImplementedError) as exc:
        err.write(f"error: {exc}\n")
        return EXIT_BAD_INPUT
    quiet = bool(getattr(args, "quiet", False))

    async def main() -> int:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        clock.start()
        return await app.run(stop)

    try:
        code = asyncio.run(main())
    except LinkError as exc:
        err.write(f"error: {exc}\n")
        return EXIT_BAD_INPUT
    finally:
        tlog.close()
    write_fly_outputs(out, session)
    if not quiet:
        for e in session.phases.events:
            print(f"{e.t_s:8.2f} s  {e.phase.value:<9} {e.text}")
    return code
