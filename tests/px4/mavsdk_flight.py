"""A scripted MAVSDK flight, the same against PX4 SITL and the stand-in; prints one JSON object.

connect, wait for a position and home, arm, take off (AUTO.TAKEOFF), start offboard at the
take-off hover, go 5 m north and 3 m up (position setpoints), stop offboard, land, wait for the
auto-disarm. Times are seconds of wall clock from the arm command, multiplied by
``--time-scale`` (the stand-in's ``--speed``) so that they are vehicle seconds on either.

    python3 tests/px4/mavsdk_flight.py --url udpin://0.0.0.0:14540 [--time-scale K]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
import time
from typing import Any

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

NORTH_M = 5.0
UP_M = 3.0
#: arrival: within this of the target (m) and slower than ARRIVE_SPEED_MPS, held 1 s
ARRIVE_M = 0.5
ARRIVE_SPEED_MPS = 0.3


class Recorder:
    """Telemetry kept by the background subscriptions (latest values + change logs)."""

    def __init__(self, scale: float) -> None:
        self.scale = scale
        self.t0 = time.monotonic()
        self.modes: list[tuple[float, str]] = []
        self.armed: list[tuple[float, bool]] = []
        self.landed: list[tuple[float, str]] = []
        self.ned: tuple[float, float, float] = (math.nan, math.nan, math.nan)
        self.vel: tuple[float, float, float] = (math.nan, math.nan, math.nan)
        self.rel_alt_m = math.nan
        self.heading_deg = math.nan
        self.track: list[tuple[float, float, float, float]] = []

    def now(self) -> float:
        """Vehicle seconds since the recorder started."""
        return (time.monotonic() - self.t0) * self.scale

    def log(self, seq: list[Any], value: Any) -> None:
        if not seq or seq[-1][1] != value:
            seq.append((self.now(), value))


async def _watch(tel: TelemetryAsync, rec: Recorder) -> None:
    async def modes() -> None:
        async for m in tel.subscribe_flight_mode():
            rec.log(rec.modes, m.name)

    async def armed() -> None:
        async for a in tel.subscribe_armed():
            rec.log(rec.armed, bool(a))

    async def landed() -> None:
        async for s in tel.subscribe_landed_state():
            rec.log(rec.landed, s.name)

    async def ned() -> None:
        async for pv in tel.subscribe_position_velocity_ned():
            p, v = pv.position, pv.velocity
            rec.ned = (p.north_m, p.east_m, p.down_m)
            rec.vel = (v.north_m_s, v.east_m_s, v.down_m_s)
            rec.track.append((round(rec.now(), 3), p.north_m, p.east_m, p.down_m))

    async def position() -> None:
        async for p in tel.subscribe_position():
            rec.rel_alt_m = p.relative_altitude_m

    async def heading() -> None:
        async for h in tel.subscribe_heading():
            rec.heading_deg = h.heading_deg

    await asyncio.gather(modes(), armed(), landed(), ned(), position(), heading())


async def _until(pred: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        await asyncio.sleep(0.02)


async def fly(url: str, scale: float) -> dict[str, Any]:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(url)
        system = await mavsdk.first_autopilot(timeout_s=30.0)
        if system is None:
            raise TimeoutError("no autopilot")
        return await _fly(TelemetryAsync(system), ActionAsync(system), OffboardAsync(system),
                          scale)


async def _fly(tel: TelemetryAsync, action: ActionAsync, offboard: OffboardAsync,
               scale: float) -> dict[str, Any]:
    wall = 60.0 / scale + 30.0  # generous wall-clock bound per phase
    async for health in tel.subscribe_health():
        if health.is_global_position_ok and health.is_home_position_ok and health.is_armable:
            break
    rec = Recorder(scale)
    watcher = asyncio.ensure_future(_watch(tel, rec))
    await _until(lambda: not math.isnan(rec.ned[0]) and not math.isnan(rec.heading_deg), wall,
                 "no position")
    out: dict[str, Any] = {"spawn_heading_deg": rec.heading_deg, "spawn_ned_m": rec.ned}
    rec.t0 = time.monotonic()
    rec.modes.clear()
    rec.log(rec.modes, (await _first(tel.subscribe_flight_mode())).name)
    await action.arm()
    await action.takeoff()
    await _until(lambda: any(m == FlightMode.TAKEOFF.name for _, m in rec.modes), wall,
                 "no TAKEOFF mode")
    await _until(lambda: rec.modes[-1][1] == FlightMode.HOLD.name, wall, "take-off not done")
    out["takeoff_done_s"] = rec.modes[-1][0]
    out["takeoff_alt_m"] = -rec.ned[2]
    n0, e0, d0 = rec.ned
    await offboard.set_position_ned(PositionNedYaw(n0, e0, d0, 0.0))
    await offboard.start()
    t_off = rec.now()
    target = (n0 + NORTH_M, e0, d0 - UP_M)
    await offboard.set_position_ned(PositionNedYaw(*target, 0.0))

    def near() -> bool:
        return (math.dist(rec.ned, target) <= ARRIVE_M
                and math.hypot(*rec.vel) <= ARRIVE_SPEED_MPS)

    await _until(near, wall, "did not arrive")
    out["arrive_s"] = rec.now() - t_off
    settle_end = time.monotonic() + 1.0 / scale
    await _until(lambda: time.monotonic() >= settle_end, wall, "")
    out["offboard_target_ned_m"] = target
    out["offboard_end_ned_m"] = rec.ned
    await offboard.stop()
    await action.land()
    t_land = rec.now()
    await _until(lambda: rec.landed[-1][1] == LandedState.ON_GROUND.name, wall, "no touchdown")
    t_touch = rec.landed[-1][0]
    await _until(lambda: not rec.armed[-1][1], wall, "no auto-disarm")
    out["land_to_touchdown_s"] = t_touch - t_land
    out["touchdown_to_disarm_s"] = rec.armed[-1][0] - t_touch
    out["land_to_disarm_s"] = rec.armed[-1][0] - t_land
    await asyncio.sleep(1.0 / scale)  # let the mode after disarm show
    out["final_ned_m"] = rec.ned
    out["final_rel_alt_m"] = rec.rel_alt_m
    out["modes"] = [m for _, m in rec.modes]
    out["mode_times_s"] = rec.modes
    out["armed"] = rec.armed
    out["landed_states"] = rec.landed
    out["track"] = rec.track
    watcher.cancel()
    return out


async def _first(stream: Any) -> Any:
    async for x in stream:
        return x
    raise RuntimeError("stream ended")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", default="udpin://0.0.0.0:14540")
    ap.add_argument("--time-scale", type=float, default=1.0)
    a = ap.parse_args()
    result = asyncio.run(asyncio.wait_for(fly(a.url, a.time_scale), 300))
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
