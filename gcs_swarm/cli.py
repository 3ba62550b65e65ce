"""`gcs-swarm` command line: parse arguments, call the app, exit with DESIGN.md's codes."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from gcs_swarm import __version__
from gcs_swarm.errors import EXIT_BAD_INPUT


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and one clear line (it already does; keep it explicit)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _port_pair(text: str) -> tuple[int, int]:
    try:
        api, remote = (int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected API,REMOTE ports, got {text!r}") from None
    if not all(1 <= p <= 65535 for p in (api, remote)):
        raise argparse.ArgumentTypeError(f"ports must be 1..65535, got {text!r}")
    return api, remote


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


WEB_DEFAULT = "127.0.0.1:8765"  # `fly --web` without a value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gcs-swarm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"gcs-swarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    check = sub.add_parser("check", help="validate a mission file")
    check.add_argument("mission")
    sim = sub.add_parser("simulate", help="kinematic simulation of eq. 10, no MAVLink")
    sim.add_argument("mission")
    sim.add_argument("--out", required=True, help="output directory")
    sim.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    sim.add_argument("--paper-model", action="store_true",
                     help="the paper's model (eq. 10 with u_max only): no separation guard "
                     "and no geofence (default: fly's safety layer)")
    plan = sub.add_parser("plan", help="plan a field survey: plan.png, plan.geojson, summary")
    plan.add_argument("mission")
    plan.add_argument("--out", required=True, help="output directory")
    plan.add_argument("--quiet", action="store_true", help="no printed summary")
    fly = sub.add_parser("fly", help="fly the mission over MAVLink (built-in simulator by default)")
    fly.add_argument("mission")
    fly.add_argument("--out", default=None, help="output directory")
    fly.add_argument("--connect", action="append", default=[], metavar="URL",
                     help="MAVLink URL (udpin://0.0.0.0:14540, udpout://, tcpout://, serial://); "
                          "repeat for several links; default: start the built-in simulator")
    fly.add_argument("--speed", default="1",
                     help="simulation speed-up K of the built-in simulator, or 'max' (as fast "
                     "as the CPUs allow; lockstep only)")
    fly.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=None,
                     help="step the simulator only as far as the coordinator has ticked "
                     "(default: on for the built-in simulator; with --connect, for a "
                     "'sim-bridge --lockstep'; never for PX4 or real vehicles)")
    fly.add_argument("--signing-key", default=None, metavar="HEX",
                     help="MAVLink 2 signing key, 64 hex digits")
    fly.add_argument("--quiet", action="store_true", help="no live view")
    fly.add_argument("--sim-ports", type=_port_pair, default=None, metavar="API,REMOTE",
                     help="built-in simulator's first bound port and first remote port "
                          "(default 14580,14540 like PX4 SITL)")
    fly.add_argument("--connect-timeout", dest="connect_timeout_s", type=_positive_float,
                     default=None, metavar="S", help="mission seconds to wait for the vehicles")
    fly.add_argument("--stop-timeout", dest="stop_timeout_s", type=_positive_float,
                     default=None, metavar="S",
                     help="wall seconds to wait for the end action after Ctrl-C, SIGTERM or "
                          "SIGHUP (default: the end action's timeout at --speed, + 5 s); a "
                          "second Ctrl-C skips the wait")
    fly.add_argument("--web", nargs="?", const=WEB_DEFAULT, default=None, metavar="[HOST:]PORT",
                     help=f"serve the live map and the operator's commands in a browser "
                          f"(default {WEB_DEFAULT}); any host but a loopback one needs the "
                          "token fly prints")
    fly.add_argument("--web-tiles", default=None, metavar="URL|none",
                     help="online map tiles for a geodetic mission, a {z}/{x}/{y} URL template "
                          "(default OpenStreetMap's, used only when its host answers); none: "
                          "a plain background")
    watch = sub.add_parser("watch", help="replay a finished fly run on the live web page")
    watch.add_argument("out_dir", metavar="OUT_DIR", help="the run's output directory")
    watch.add_argument("--mission", default=None,
                       help="the mission file flown (default: the one summary.json names)")
    watch.add_argument("--web", default=WEB_DEFAULT, metavar="[HOST:]PORT",
                       help=f"where to serve the page (default {WEB_DEFAULT}); any host but a "
                            "loopback one needs the token printed")
    watch.add_argument("--web-tiles", default=None, metavar="URL|none",
                       help="online map tiles, as for fly")
    watch.add_argument("--speed", type=_positive_float, default=1.0,
                       help="task seconds replayed per wall second (default 1)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from gcs_swarm import app  # heavy imports (matplotlib, scipy) only after parsing

    try:
        if args.command == "check":
            return app.run_check(args.mission)
        if args.command == "simulate":
            return app.run_simulate(args.mission, args.out, quiet=args.quiet,
                                    paper=args.paper_model)
        if args.command == "plan":
            from gcs_swarm.survey.plan_command import run_plan

            return run_plan(args.mission, args.out, quiet=args.quiet)
        if args.command == "watch":
            from gcs_swarm.web.watch import run_watch

            return run_watch(args)
        if args.command == "fly":
            from gcs_swarm.fly import run_fly

            return run_fly(args)
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
