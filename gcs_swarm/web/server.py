"""The live page's web server (aiohttp), in the run's own event loop.

``GET /`` is the page (`static/index.html`), ``/static/...`` its scripts, styles and the
vendored Leaflet; ``GET /ws`` a WebSocket that streams, as JSON text messages:

* ``scene`` on connect and whenever it changes (`state.scene`, plus ``tiles``: the online tile
  layer, or null for a plain background);
* ``coverage`` (the covered cells' bits) whenever new ground was covered;
* ``state`` at every publish (`state.state`);
* ``reply`` to each command the client sent: ``{"type": "command", "id": any, "name": one
  of `operator.COMMANDS`, "sys_id": int for land and rtl}`` -> ``{"type": "reply", "id",
  "accepted", "text"}``.

``POST /command`` takes the same command as a JSON body and answers with the reply.

The stream publishes every `STREAM_PERIOD_S` of the run's clock (6.7 Hz in mission time, a
margin over the issue's 5 Hz), at least every MAX_PERIOD_WALL_S and at most every
MIN_PERIOD_WALL_S of wall time (10 to 30 Hz): a run sped up K times is drawn at >= 5 Hz of its
own time up to K = 6 (then 30 Hz of wall time). A client that reads slowly skips states (it
always gets the latest), never holds up the loop.

Who may use it: bound to a loopback address, requests must name a loopback host (a web page
elsewhere cannot reach it by DNS rebinding); bound to any other address, every request must
carry the run's token (``?token=`` once, then a cookie; or ``Authorization: Bearer``), else
403. WebSocket and command requests from a page of another origin are refused (403) either
way: a page on the internet cannot drive the vehicles through the operator's browser.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import logging
import math
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from aiohttp import WSMsgType, web
from yarl import URL

from gcs_swarm.coordinator.operator import COMMANDS, CommandReply, OperatorCommand

from . import WebError

STATIC_DIR = Path(__file__).parent / "static"
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
STREAM_PERIOD_S = 0.15  # mission seconds between states: 6.7 Hz in the run's own clock
MAX_PERIOD_WALL_S = 0.1  # at least 10 states per wall second
MIN_PERIOD_WALL_S = 1.0 / 30.0  # at most 30 (a run at --speed max)
#: wall seconds between coverage messages (each is the whole grid, up to 8 KiB of bits: the
#: covered ground grows slowly, the vehicles move fast)
COVERAGE_PERIOD_WALL_S = 0.5
#: OpenStreetMap's standard tile layer (its tile usage policy applies)
DEFAULT_TILES = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"
TILES_ATTRIBUTION = "&copy; OpenStreetMap contributors"
TILE_PROBE_TIMEOUT_S = 3.0  # wall seconds to reach the tile host before a plain background
COOKIE = "gcs_swarm_token"
log = logging.getLogger(__name__)


class Feed(Protocol):
    """What the server serves (`feed.SessionFeed`)."""

    @property
    def finished(self) -> bool: ...
    def wall_s(self, mission_s: float) -> float: ...
    def scene_key(self) -> object: ...
    def scene(self) -> dict[str, Any]: ...
    def state(self) -> dict[str, Any]: ...
    def coverage_message(self) -> dict[str, Any]: ...
    def advance(self) -> None: ...
    async def command(self, cmd: OperatorCommand) -> CommandReply: ...


@dataclass(frozen=True)
class Endpoint:
    """Where the server listens."""

    host: str
    port: int

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)


def parse_endpoint(text: str) -> Endpoint:
    """``[HOST:]PORT`` (``[::1]:8765`` for IPv6): the default host 127.0.0.1; port 0 picks
    a free one. ValueError with what was wrong."""
    text = text.strip()
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = DEFAULT_HOST, text
    host = host.strip("[]") or DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"--web wants [HOST:]PORT, e.g. 8765 or 0.0.0.0:8765, got "
                         f"{text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"--web: port {port} is not in 0..65535")
    return Endpoint(host, port)


def is_loopback(host: str) -> bool:
    """``localhost`` or a loopback address (127.0.0.0/8, ::1)."""
    if host.lower() in ("localhost", "localhost."):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def parse_command(data: Any) -> OperatorCommand:
    """An `OperatorCommand` from a command message; ValueError saying what is wrong."""
    if not isinstance(data, dict):
        raise ValueError("a command is a JSON object")
    name = data.get("name")
    if name not in COMMANDS:
        raise ValueError(f"unknown command {name!r} (one of {', '.join(COMMANDS)})")
    sys_id = data.get("sys_id")
    if name in ("land", "rtl"):
        if not isinstance(sys_id, int) or isinstance(sys_id, bool) or not 1 <= sys_id <= 255:
            raise ValueError(f"{name} needs a vehicle: sys_id 1..255, got {sys_id!r}")
        return OperatorCommand(name, sys_id)
    if sys_id is not None:
        raise ValueError(f"{name} is for the whole mission: no sys_id")
    return OperatorCommand(name)


class _Client:
    """One WebSocket: what it was last sent, and replies waiting to go."""

    def __init__(self, ws: web.WebSocketResponse) -> None:
        self.ws = ws
        self.wake = asyncio.Event()
        self.replies: list[str] = []
        self.scene = self.coverage = self.state = -1  # versions sent


class WebServer:
    """Serves ``feed`` at ``endpoint`` (module docstring). ``token``: required of every
    request (None: none; `needs_token` says when one must be made). ``tiles``: the online
    tile layer's URL template (None: never)."""

    def __init__(self, feed: Feed, endpoint: Endpoint, *, token: str | None = None,
                 tiles: str | None = DEFAULT_TILES) -> None:
        if token is None and not endpoint.loopback:
            raise ValueError("a server bound off loopback needs a token")
        self.feed = feed
        self.endpoint = endpoint
        self.token = token
        self.tiles_template = tiles
        self.tiles: dict[str, str] | None = None  # set once the tile host answered
        self.port = endpoint.port
        self._clients: set[_Client] = set()
        self._scene_key: object = object()
        self._versions = {"scene": 0, "coverage": -1, "state": 0}
        self._frames: dict[str, str] = {}
        self._coverage_wall_s = -math.inf  # when the last coverage message was built
        self._runner: web.AppRunner | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self.published = 0  # states built (for tests and the log)
        app = web.Application(middlewares=[self._guard])
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_post("/command", self._post_command)
        app.router.add_static("/static/", STATIC_DIR)
        self.app = app

    @staticmethod
    def needs_token(endpoint: Endpoint) -> bool:
        return not endpoint.loopback

    @staticmethod
    def new_token() -> str:
        return secrets.token_urlsafe(18)

    @property
    def url(self) -> str:
        """The page's address (with the token when one is needed)."""
        host = self.endpoint.host
        if host in ("0.0.0.0", "::", ""):  # every interface: this machine's name for it
            host = "127.0.0.1" if host != "::" else "::1"
        shown = f"[{host}]" if ":" in host else host
        query = f"?token={self.token}" if self.token else ""
        return f"http://{shown}:{self.port}/{query}"

    # ---- life ------------------------------------------------------------------------------

    async def start(self) -> None:
        """Listen; WebError if the address cannot be had."""
        runner = web.AppRunner(self.app, access_log=None, handle_signals=False,
                               shutdown_timeout=1.0)
        await runner.setup()
        site = web.TCPSite(runner, self.endpoint.host, self.endpoint.port)
        try:
            await site.start()
        except OSError as exc:
            await runner.cleanup()
            raise WebError(f"--web: cannot listen on {self.endpoint.host}:"
                           f"{self.endpoint.port}: {exc.strerror or exc}") from None
        self._runner = runner
        server = site._server  # (aiohttp keeps the bound sockets there)
        sockets = getattr(server, "sockets", None) or []
        if sockets:
            self.port = int(sockets[0].getsockname()[1])
        self._tasks.append(asyncio.create_task(self._publish_loop(), name="web-publish"))
        if self.tiles_template:
            self._tasks.append(asyncio.create_task(self._probe_tiles(), name="web-tiles"))

    async def close(self) -> None:
        """Send every client the last state, then close."""
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t
        self._tasks.clear()
        if self._clients:
            self._publish(final=True)
            with contextlib.suppress(Exception):
                async with asyncio.timeout(1.0):  # a client that does not read is left
                    for c in list(self._clients):
                        await self._send_pending(c)
        for c in list(self._clients):
            with contextlib.suppress(Exception):
                await c.ws.close(message=b"the run is over")
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def __aenter__(self) -> WebServer:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # ---- publishing ------------------------------------------------------------------------

    def period_wall_s(self) -> float:
        """Wall seconds between states (module docstring)."""
        return min(max(self.feed.wall_s(STREAM_PERIOD_S), MIN_PERIOD_WALL_S),
                   MAX_PERIOD_WALL_S)

    async def _publish_loop(self) -> None:
        """Publish on a fixed schedule (each due time one period after the last, so sleeps
        that overrun do not lower the rate); a loop that fell behind starts afresh."""
        due = time.monotonic()
        idle_s = -math.inf
        while True:
            if self._clients:
                self._publish()
            elif due - idle_s >= COVERAGE_PERIOD_WALL_S:  # no page: keep up, a little at a time
                self.feed.advance()
                idle_s = due
            period = self.period_wall_s()
            due += period
            now = time.monotonic()
            if due < now - period:
                due = now
            await asyncio.sleep(max(due - now, 0.0))

    def _publish(self, *, final: bool = False) -> None:
        """Build the messages once for every client, and wake them; ``final``: the last
        time (the coverage too, however recent the last one)."""
        feed = self.feed
        key = feed.scene_key()
        if key != self._scene_key or "scene" not in self._frames:
            self._scene_key = key
            self._set_scene()
        self._frames["state"] = json.dumps(feed.state(), separators=(",", ":"))
        self._versions["state"] += 1
        now = time.monotonic()
        if final or now - self._coverage_wall_s >= COVERAGE_PERIOD_WALL_S:
            cov = feed.coverage_message()
            if cov.get("version") != self._versions["coverage"]:
                self._versions["coverage"] = int(cov.get("version", 0))
                self._frames["coverage"] = json.dumps(cov, separators=(",", ":"))
                self._coverage_wall_s = now
        self.published += 1
        for c in self._clients:
            c.wake.set()

    def _set_scene(self) -> None:
        msg = {**self.feed.scene(), "tiles": self.tiles, "token_required": self.token is not None}
        self._frames["scene"] = json.dumps(msg, separators=(",", ":"))
        self._versions["scene"] += 1

    async def _probe_tiles(self) -> None:
        """Offer the tile layer once its host takes a connection (never, offline)."""
        assert self.tiles_template is not None
        url = URL(self.tiles_template.replace("{s}", "a"))
        host, port = url.host, url.port
        if not host or not port:
            log.warning("web: tile URL %s has no host: plain background", self.tiles_template)
            return
        try:
            async with asyncio.timeout(TILE_PROBE_TIMEOUT_S):
                _, writer = await asyncio.open_connection(host, port)
            writer.close()
        except (OSError, TimeoutError) as exc:
            log.info("web: tile host %s:%s not reachable (%s): plain background", host, port,
                     exc)
            return
        self.tiles = {"url": self.tiles_template, "attribution": TILES_ATTRIBUTION}
        log.info("web: tile host %s reachable: online map tiles", host)
        self._set_scene()
        for c in self._clients:
            c.wake.set()

    async def _send_pending(self, c: _Client) -> None:
        """Whatever ``c`` has not had yet: replies, then scene, coverage, state."""
        ws = c.ws
        while c.replies:
            await ws.send_str(c.replies.pop(0))
        for kind in ("scene", "coverage", "state"):
            version = self._versions[kind]
            frame = self._frames.get(kind)
            if frame is not None and getattr(c, kind) != version:
                setattr(c, kind, version)
                await ws.send_str(frame)

    # ---- requests --------------------------------------------------------------------------

    def _refusal(self, request: web.Request) -> str | None:
        """Why ``request`` is refused (module docstring), or None."""
        host = request.url.host or ""
        if self.endpoint.loopback and not is_loopback(host):
            return f"this server answers to localhost only, not to host {host!r}"
        if request.path in ("/ws", "/command"):
            origin = request.headers.get("Origin")
            if origin is not None and origin != f"{request.scheme}://{request.host}":
                return f"requests from another origin ({origin}) are refused"
        if self.token is not None and not self._has_token(request):
            return ("a token is needed: open the page at the address fly printed "
                    "(http://HOST:PORT/?token=...)")
        return None

    def _has_token(self, request: web.Request) -> bool:
        assert self.token is not None
        given = [request.query.get("token"), request.cookies.get(COOKIE)]
        auth = request.headers.get("Authorization", "")
        if auth.startswith("Bearer "):
            given.append(auth[7:])
        return any(g is not None and hmac.compare_digest(g.encode(), self.token.encode())
                   for g in given)

    @web.middleware
    async def _guard(self, request: web.Request, handler: Any) -> web.StreamResponse:
        refusal = self._refusal(request)
        if refusal is not None:
            return web.Response(status=403, text=refusal + "\n")
        response: web.StreamResponse = await handler(request)
        if (self.token is not None and request.query.get("token") == self.token
                and not isinstance(response, web.WebSocketResponse)):
            response.set_cookie(COOKIE, self.token, httponly=True, samesite="Strict")
        return response

    async def _index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC_DIR / "index.html",
                                headers={"Cache-Control": "no-store"})

    async def _reply(self, data: Any) -> dict[str, Any]:
        """The reply to one command message."""
        ref = data.get("id") if isinstance(data, dict) else None
        try:
            cmd = parse_command(data)
        except ValueError as exc:
            return {"type": "reply", "id": ref, "accepted": False, "text": f"refused: {exc}"}
        reply = await self.feed.command(cmd)
        log.info("web: operator command %s: %s", cmd.describe(), reply.text)
        return {"type": "reply", "id": ref, "accepted": reply.accepted, "text": reply.text}

    async def _post_command(self, request: web.Request) -> web.Response:
        try:
            data = await request.json()
        except ValueError:
            return web.json_response({"type": "reply", "accepted": False,
                                      "text": "refused: the body is not JSON"}, status=400)
        return web.json_response(await self._reply(data))

    async def _websocket(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=64 * 1024)
        await ws.prepare(request)
        client = _Client(ws)
        self._clients.add(client)
        if "state" not in self._frames:
            self._publish()  # the first client gets a state at once
        client.wake.set()
        sender = asyncio.create_task(self._sender(client), name="web-client")
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    data = json.loads(msg.data)
                except ValueError:
                    data = None
                if isinstance(data, dict) and data.get("type") == "command":
                    client.replies.append(json.dumps(await self._reply(data)))
                    client.wake.set()
        finally:
            self._clients.discard(client)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, ConnectionError):
                await sender
        return ws

    async def _sender(self, c: _Client) -> None:
        try:
            while not c.ws.closed:
                await c.wake.wait()
                c.wake.clear()
                await self._send_pending(c)
        except (ConnectionError, RuntimeError):  # the client went away mid-send
            return
