"""``sim-bridge``: run N simulated PX4-like quadrotors on MAVLink/UDP until interrupted.

Exit status: 0 after SIGINT/SIGTERM; 1 if the simulator could not start or failed while
running (e.g. a port is taken); 2 for bad arguments or a bad spawn file (a message, no
traceback).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import math
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

import yaml

from gcs_swarm.mavlink import SigningKey, SigningKeyError
from sim_bridge.endpoint import PortPlan
from sim_bridge.failures import FailureEvent, FailureSpecError, parse_fail
from sim_bridge.link_model import LINK_SPEC_HELP, LinkSpecError, parse_link
from sim_bridge.world import PX4_DEFAULT_ORIGIN, SimBridge, SimConfig, grid_spawn


class UsageError(ValueError):
    """A bad command-line value or input file (exit status 2)."""


def parse_origin(text: str) -> tuple[float, float, float]:
    """``LAT,LON,ALT`` (degrees, degrees, metres AMSL)."""
    parts = text.split(",")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise UsageError(
            f"--origin {text!r}: expected LAT,LON,ALT, e.g. 47.397742,8.545594,488"
        ) from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
        raise UsageError(f"--origin {text!r}: latitude/longitude out of range")
    return lat, lon, alt


def parse_spawn(text: str, count: int) -> tuple[tuple[float, float, float], ...]:
    """``grid:SPACING`` or a YAML file: a list of [x, y, z] ENU metres or {vehicles: [...]}."""
    if text.startswith("grid:"):
        try:
            spacing = float(text.removeprefix("grid:"))
            grid = grid_spawn(count, spacing)
        except ValueError as exc:
            raise UsageError(f"--spawn {text!r}: {exc}") from None
        return tuple((float(x), float(y), float(z)) for x, y, z in grid)
    path = Path(text)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise UsageError(f"--spawn {text}: cannot read file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"--spawn {text}: not valid YAML: {exc}") from None
    key = ""
    if isinstance(data, dict):
        if set(data) != {"vehicles"}:
            raise UsageError(f"{text}: expected a list of [x, y, z] or a mapping with 'vehicles'")
        data, key = data["vehicles"], "vehicles"
    if not isinstance(data, list):
        raise UsageError(f"{text}: expected a list of [x, y, z] ENU metres")
    if len(data) != count:
        raise UsageError(f"{text}: {len(data)} spawn points but --count {count}")
    points = []
    for k, item in enumerate(data):
        where = f"{text}: {key}[{k}]" if key else f"{text}: [{k}]"
        if not (isinstance(item, list) and len(item) == 3):
            raise UsageError(f"{where}: expected [x, y, z] in metres, got {item!r}")
        try:
            x, y, z = (float(v) for v in item)
        except (TypeError, ValueError):
            raise UsageError(f"{where}: not numbers: {item!r}") from None
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise UsageError(f"{where}: not finite: {item!r}")
        points.append((x, y, z))
    return tuple(points)


def parse_speed(text: str) -> float:
    """``--speed``: a positive number, or ``max`` (inf: no wall-clock pace)."""
    if text.strip().lower() == "max":
        return math.inf
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'max', got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also documents the options)."""
    p = argparse.ArgumentParser(
        prog="sim-bridge",
        description="MAVLink PX4-SITL stand-in: N quadrotors on UDP (PX4 SITL's ports).",
    )
    p.add_argument("--count", type=int, required=True, help="number of vehicles (1..254)")
    p.add_argument("--sysid-base", type=int, default=1,
                   help="system id of the first vehicle (default 1; PX4 start.sh's SYSID_BASE)")
    p.add_argument(
        "--speed",
        type=parse_speed,
        default=1.0,
        help="sim time / wall time (default 1); 'max': as fast as the CPU and, with "
        "--lockstep, the ground station allow",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="step the world only as far as the ground station grants (SIM_LOCKSTEP_GRANT), "
        "as PX4 SITL steps its simulator: the same trajectory at any speed and load",
    )
    p.add_argument("--fdm", choices=("rigid", "jsbsim"), default="rigid")
    p.add_argument(
        "--origin",
        default=",".join(str(v) for v in PX4_DEFAULT_ORIGIN),
        help="world origin LAT,LON,ALT (deg, deg, m AMSL; default PX4's)",
    )
    p.add_argument("--spawn", default="grid:3", help="grid:SPACING (m) or a YAML file")
    p.add_argument("--gcs-mirror", action="store_true", help="also talk to 127.0.0.1:14550")
    p.add_argument(
        "--mirror-port-base",
        type=int,
        default=18570,
        help="with --gcs-mirror: vehicle i binds this + i",
    )
    p.add_argument(
        "--mirror-remote-port", type=int, default=14550, help="with --gcs-mirror: where it sends"
    )
    p.add_argument("--signing-key", help="MAVLink 2 signing key, 64 hex digits")
    p.add_argument("--seed", type=int, default=0, help="random seed (wind, noise, link loss)")
    p.add_argument(
        "--fail",
        action="append",
        default=[],
        metavar="SYSID:KIND[=V]@Ts",
        help="failure at sim time, e.g. 3:kill@21s, 2:link-loss=30%%@10s, 2:link-delay=0.2s@10s, "
        "2:link-cut@10s, 4:battery=10%%@30s (repeatable)",
    )
    p.add_argument(
        "--link",
        action="append",
        default=[],
        metavar="SPEC",
        help="link faults in simulation time, seeded by --seed (repeatable; a rule for one "
        f"system id wins over one for all): {LINK_SPEC_HELP.replace('%', '%%')}",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind and stream to")
    p.add_argument("--api-port-base", type=int, default=14580, help="vehicle i binds this + i")
    p.add_argument(
        "--remote-port-base", type=int, default=14540, help="vehicle i streams to this + min(i, 9)"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log failures and warnings")
    return p


def config_from_args(args: argparse.Namespace) -> SimConfig:
    """Validate parsed arguments into a SimConfig; UsageError with a clear message."""
    if not 1 <= args.count <= 254:
        raise UsageError(f"--count must be 1..254, got {args.count}")
    if not args.speed > 0:
        raise UsageError(f"--speed must be a positive number or 'max', got {args.speed}")
    if math.isinf(args.speed) and not args.lockstep:
        raise UsageError("--speed max needs --lockstep (nothing else would hold the world back)")
    try:
        key = SigningKey.from_hex(args.signing_key) if args.signing_key else None
        failures: tuple[FailureEvent, ...] = tuple(parse_fail(spec) for spec in args.fail)
        links = tuple(rule for spec in args.link for rule in parse_link(spec))
    except (SigningKeyError, FailureSpecError, LinkSpecError) as exc:
        raise UsageError(str(exc)) from None
    for port in (args.api_port_base, args.remote_port_base, args.mirror_port_base,
                 args.mirror_remote_port):
        if not 1 <= port <= 65535 - args.count:
            raise UsageError(f"port base {port} out of range")
    try:
        return SimConfig(
            count=args.count,
            sysid_base=args.sysid_base,
            speed=args.speed,
            lockstep=args.lockstep,
            fdm=args.fdm,
            origin=parse_origin(args.origin),
            spawn_enu_m=parse_spawn(args.spawn, args.count),
            gcs_mirror=args.gcs_mirror,
            signing_key=key,
            seed=args.seed,
            failures=failures,
            links=links,
            ports=PortPlan(
                host=args.host,
                api_port_base=args.api_port_base,
                remote_port_base=args.remote_port_base,
                mirror_port_base=args.mirror_port_base,
                mirror_remote_port=args.mirror_remote_port,
            ),
        )
    except UsageError:
        raise
    except ValueError as exc:
        raise UsageError(str(exc)) from None


async def run(config: SimConfig) -> int:
    """Run until SIGINT/SIGTERM; print ready lines and, at shutdown, the signing counters."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        async with SimBridge(config) as sim:
            for line in sim.ready_lines():
                print(line, flush=True)
            world_task = asyncio.ensure_future(sim.run_forever())
            stop_task = asyncio.ensure_future(stop.wait())
            await asyncio.wait({world_task, stop_task}, return_when=asyncio.FIRST_COMPLETED)
            stop_task.cancel()
            if world_task.done() and world_task.exception() is not None:
                print(f"sim-bridge: simulation failed: {world_task.exception()!r}", file=sys.stderr)
                return 1
            world_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await world_task
            if sim.slow_warning:
                print(sim.slow_warning, file=sys.stderr)
            counters = sim.signing_summary()
            if counters:
                print("signing: " + " ".join(f"{k}={v}" for k, v in counters.items()), flush=True)
            print(
                f"sim-bridge: stopped at sim time {sim.clock.now_s:.1f} s "
                f"({sim.clock.real_time_factor():.2f}x real time)",
                flush=True,
            )
    except OSError as exc:
        print(
            f"sim-bridge: cannot open the vehicles' UDP ports ({exc}); is another simulator or "
            "PX4 SITL running?",
            file=sys.stderr,
        )
        return 1
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(name)s: %(message)s",
    )
    try:
        config = config_from_args(args)
    except UsageError as exc:
        print(f"sim-bridge: error: {exc}", file=sys.stderr)
        return 2
    return asyncio.run(run(config))


if __name__ == "__main__":
    sys.exit(main())
