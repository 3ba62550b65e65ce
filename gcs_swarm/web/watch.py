"""`gcs-swarm watch OUT_DIR [--mission FILE] [--web [HOST:]PORT] [--speed K]`: serve a
finished run's replay (`replay`) on the live page until Ctrl-C.

The replay's clock starts when the first page asks for a state (a page opened late still sees
the whole run) and runs ``speed`` task seconds per wall second; the last frame holds. The
token rule is `fly --web`'s: off loopback a fresh token, printed with the address.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import time
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from gcs_swarm.errors import EXIT_BAD_INPUT

from . import WebError
from .replay import ReplayError, ReplayFeed, load_recording
from .server import DEFAULT_TILES, WebServer, parse_endpoint

DEFAULT_WEB = "127.0.0.1:8765"


class StartOnFirstRead:
    """Task seconds since the first call, at ``speed`` per wall second (0 at that call)."""

    def __init__(self, speed: float) -> None:
        self.speed = speed
        self._t0: float | None = None

    def __call__(self) -> float:
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = now
        return (now - self._t0) * self.speed


def run_watch(args: argparse.Namespace) -> int:
    """Serve the replay until interrupted; exit 0, or 2 for a bad directory or address."""
    err = Console(stderr=True, highlight=False, soft_wrap=True)

    def fail(text: str) -> int:
        err.print(f"[red]error:[/red] {escape(text)}")
        return EXIT_BAD_INPUT

    try:
        endpoint = parse_endpoint(getattr(args, "web", None) or DEFAULT_WEB)
        speed = float(getattr(args, "speed", None) or 1.0)
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"--speed must be a positive number, got {speed:g}")
        mission = getattr(args, "mission", None)
        rec = load_recording(Path(args.out_dir), Path(mission) if mission else None)
    except (ValueError, ReplayError) as exc:
        return fail(str(exc))
    tiles = getattr(args, "web_tiles", None)
    if tiles is not None and tiles.strip().lower() in ("", "none", "off"):
        tiles = None
    elif tiles is None:
        tiles = DEFAULT_TILES

    from gcs_swarm.geometry import warm_up

    warm_up()  # the cells' kernels: compiled or loaded now, not while the replay runs

    async def main() -> None:
        feed = ReplayFeed(rec, StartOnFirstRead(speed), speed=speed)
        token = WebServer.new_token() if WebServer.needs_token(endpoint) else None
        server = WebServer(feed, endpoint, token=token, tiles=tiles)
        await server.start()
        try:
            err.print(f"watch: {escape(server.url)}  (replay of {rec.mission.name}, "
                      f"{feed.end_s:.0f} s of task at {speed:g}x; Ctrl-C ends)")
            await asyncio.Event().wait()  # until Ctrl-C
        finally:
            await server.close()

    try:
        asyncio.run(main())
    except WebError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        with contextlib.suppress(Exception):
            err.print("watch: stopped")
    return 0
