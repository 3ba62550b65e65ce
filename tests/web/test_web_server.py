"""The live page's server (`gcs_swarm.web.server`) on a real socket, serving a real `FlyApp`
(its session waiting for vehicles that never come): the stream's rate in the run's own clock,
who may connect (loopback hosts only; a token off loopback; no other origin), and commands
refused or carried out through the control loop with their reasons."""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
import socket
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

import aiohttp
import numpy as np
import pytest
from test_fly_helpers import BARRIER3, fly_args, free_port_bases, write_mission
from web_fleet import moving_mission

from gcs_swarm.clocks import MissionClock
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.errors import EXIT_BAD_INPUT
from gcs_swarm.fly import FlyApp, run_fly
from gcs_swarm.web import feed as feed_module
from gcs_swarm.web.feed import SessionFeed
from gcs_swarm.web.server import Endpoint, WebServer, parse_endpoint

WAIT_S = 10.0  # wall seconds any awaited condition gets
RATE_HZ = 5.0  # the stream rate


@contextlib.asynccontextmanager
async def served(speed: float = 1.0, host: str = "127.0.0.1", token: str | None = None,
                 run: bool = True) -> AsyncIterator[tuple[WebServer, FlyApp]]:
    """A FlyApp (no vehicles: it waits in CONNECT) and its web server, as `fly --web` wires
    them; ``run``: the control loop ticks."""
    session = CoordinatorSession(moving_mission(), config=PhaseConfig(connect_timeout_s=600.0))
    clock = MissionClock(speed)
    clock.start()
    app = FlyApp(session, ["udpin://127.0.0.1:0"], clock, None, None)
    await app.open()
    feed = SessionFeed(session, clock.now_s, wall_s=clock.wall_s,
                       link_quality=app.core.link_quality, submit=app.request)
    server = WebServer(feed, Endpoint(host, 0), token=token, tiles=None)
    await server.start()
    task = asyncio.create_task(app.run()) if run else None
    try:
        yield server, app
    finally:
        if task is not None and not task.done():
            session.stop(clock.now_s(), "test over")
            with contextlib.suppress(Exception):
                async with asyncio.timeout(WAIT_S):
                    await task
        await server.close()
        await app.close()
        session.close()


async def _messages(ws: aiohttp.ClientWebSocketResponse, until: Callable[[dict], bool],
                    kinds: tuple[str, ...] = ("state",)) -> list[tuple[float, dict]]:
    """(wall s received, message) of the given kinds until one satisfies ``until``."""
    out = []
    async with asyncio.timeout(WAIT_S):
        async for msg in ws:
            data = json.loads(msg.data)
            if data["type"] in kinds:
                out.append((time.monotonic(), data))
                if until(data):
                    return out
    raise AssertionError("the stream ended")


def run(coro: Any) -> Any:
    return asyncio.run(coro)


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_the_stream_is_at_least_5_hz_in_the_runs_clock(speed: float) -> None:
    async def scenario() -> None:
        async with (served(speed) as (server, _app), aiohttp.ClientSession() as http,
                    http.ws_connect(f"http://127.0.0.1:{server.port}/ws") as ws):
            first = await _messages(ws, lambda m: True, ("scene",))
            assert first[0][1]["mission"] == "web-fake"
            states = await _messages(ws, lambda m: m["t_s"] >= 3.0 * speed)
        t = [m["t_s"] for _, m in states[1:]]  # (the first may be the one built at connect)
        wall = [w for w, _ in states[1:]]
        assert len(t) >= 10
        mission_rate = (len(t) - 1) / (t[-1] - t[0])  # states per second of the run's clock
        wall_rate = (len(t) - 1) / (wall[-1] - wall[0])
        print(f"speed {speed:g}: {mission_rate:.1f} states per mission s, {wall_rate:.1f} per "
              "wall s")
        assert mission_rate >= RATE_HZ, (mission_rate, wall_rate)
        assert wall_rate >= RATE_HZ
        assert all(np.diff(t) > 0)  # every state is new

    run(scenario())


def test_off_loopback_every_request_needs_the_token() -> None:
    token = WebServer.new_token()

    async def scenario() -> None:
        async with served(host="0.0.0.0", token=token, run=False) as (server, _app):
            base = f"http://127.0.0.1:{server.port}"
            assert server.url == f"http://127.0.0.1:{server.port}/?token={token}"
            async with aiohttp.ClientSession() as http:
                for path in ("/", "/?token=wrong", "/static/app.js"):
                    async with http.get(base + path) as r:
                        assert r.status == 403, path
                        assert "token" in await r.text()
                async with http.post(base + "/command", json={"name": "abort"}) as r:
                    assert r.status == 403
                with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                    await http.ws_connect(base + "/ws")
                assert refused.value.status == 403
            # the page's address with the token: the page, then a cookie for the rest
            jar = aiohttp.CookieJar(unsafe=True)  # (cookies for an IP address host)
            async with aiohttp.ClientSession(cookie_jar=jar) as http:
                async with http.get(f"{base}/?token={token}") as r:
                    assert r.status == 200 and "leaflet.js" in await r.text()
                for path in ("/static/app.js", "/static/vendor/leaflet/leaflet.js",
                             "/static/vendor/leaflet/LICENSE"):
                    async with http.get(base + path) as r:
                        assert r.status == 200, path
                async with http.ws_connect(base + "/ws") as ws:
                    scene = await _messages(ws, lambda m: True, ("scene",))
                    assert scene[0][1]["token_required"] is True
                # the page's origin is its own; any other is refused, token or not
                with pytest.raises(aiohttp.WSServerHandshakeError) as other:
                    await http.ws_connect(base + "/ws", origin="http://example.org")
                assert other.value.status == 403
            bearer = {"Authorization": f"Bearer {token}"}
            async with (aiohttp.ClientSession(headers=bearer) as http,
                        http.ws_connect(base + "/ws") as ws):
                await _messages(ws, lambda m: True, ("scene",))

    run(scenario())


def test_on_loopback_no_token_but_only_loopback_host_names() -> None:
    async def scenario() -> None:
        async with served(run=False) as (server, _app), aiohttp.ClientSession() as http:
            base = f"http://127.0.0.1:{server.port}"
            assert server.token is None and server.url == f"{base}/"
            async with http.get(base + "/") as r:
                assert r.status == 200
            async with http.get(f"http://localhost:{server.port}/") as r:
                assert r.status == 200
            # a name that resolved to 127.0.0.1 for a page elsewhere (DNS rebinding)
            async with http.get(base + "/", headers={"Host": f"evil.example:{server.port}"}) as r:
                assert r.status == 403
            with pytest.raises(aiohttp.WSServerHandshakeError) as other:
                await http.ws_connect(base + "/ws", origin="http://evil.example")
            assert other.value.status == 403

    run(scenario())
    with pytest.raises(ValueError, match="needs a token"):
        WebServer(None, Endpoint("0.0.0.0", 0))  # type: ignore[arg-type]


async def _command(ws: aiohttp.ClientWebSocketResponse, ref: int, **cmd: Any) -> dict:
    await ws.send_json({"type": "command", "id": ref, **cmd})
    replies = await _messages(ws, lambda m: m.get("id") == ref, ("reply",))
    return replies[-1][1]


def test_commands_are_refused_with_their_reason_or_carried_out_by_the_loop() -> None:
    async def scenario() -> None:
        async with served() as (server, app), aiohttp.ClientSession() as http:
            session = app.session
            base = f"http://127.0.0.1:{server.port}"
            async with http.ws_connect(base + "/ws") as ws:
                r = await _command(ws, 1, name="pause")
                assert r == {"type": "reply", "id": 1, "accepted": False,
                             "text": "pause the task (F(t) holds): refused: nothing to pause "
                                     "in phase connect (only the task pauses)"}
                r = await _command(ws, 2, name="land")
                assert not r["accepted"] and "land needs a vehicle" in r["text"]
                r = await _command(ws, 3, name="fly-away")
                assert not r["accepted"] and "unknown command 'fly-away'" in r["text"]
                r = await _command(ws, 4, name="land", sys_id=2)
                assert not r["accepted"] and "vehicle 2 is not in this mission" in r["text"]
                async with http.post(base + "/command", json={"name": "resume"}) as resp:
                    assert (await resp.json())["text"] == "resume the task: refused: not paused"
                # refusals are in the mission log, as the terminal keys' are
                texts = [e.text for e in session.phases.events]
                assert "operator: pause the task (F(t) holds) refused: nothing to pause in " \
                       "phase connect (only the task pauses)" in texts
                assert "operator: land vehicle 2 refused: vehicle 2 is not in this mission" \
                       in texts
                r = await _command(ws, 5, name="abort")
                assert r["accepted"] and r["text"].startswith("abort the mission")
                assert any("operator: abort the mission" in e.text
                           for e in session.phases.events)
                finished = await _messages(ws, lambda m: m["finished"])
                assert finished[-1][1]["phase"] == Phase.ABORTED.value
                r = await _command(ws, 6, name="land-all")
                assert r["text"] == ("land every vehicle (ends the mission): refused: the "
                                     "mission is over")

    run(scenario())


def test_a_command_the_loop_does_not_take_in_time_is_refused_and_never_carried_out(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(feed_module, "COMMAND_WAIT_WALL_S", 0.3)

    async def scenario() -> None:
        async with served(run=False) as (server, app), aiohttp.ClientSession() as http:
            async with http.ws_connect(f"http://127.0.0.1:{server.port}/ws") as ws:
                r = await _command(ws, 1, name="abort")
            assert not r["accepted"] and "did not take it within 0.3 s" in r["text"]
            app.tick(app.clock.now_s())  # the loop ticks at last: the abort was taken back
            assert app.session.phases.phase is Phase.CONNECT
            assert not any(e.text.startswith("operator:") for e in app.session.phases.events)

    run(scenario())


def test_the_last_state_reaches_the_page_when_the_run_ends() -> None:
    async def scenario() -> None:
        async with (served(run=False) as (server, app), aiohttp.ClientSession() as http,
                    http.ws_connect(f"http://127.0.0.1:{server.port}/ws") as ws):
            await _messages(ws, lambda m: True)
            app.session.stop(app.clock.now_s(), "test: the run ends")
            app.tick(app.clock.now_s())
            await server.close()  # as fly does once the run is over
            last = await _messages(ws, lambda m: m["finished"])
            assert last[-1][1]["phase"] == Phase.ABORTED.value
            assert (await ws.receive()).type in (aiohttp.WSMsgType.CLOSE,
                                                 aiohttp.WSMsgType.CLOSED)

    run(scenario())


@pytest.mark.parametrize(("text", "host", "port"), [
    ("8765", "127.0.0.1", 8765), ("0.0.0.0:9000", "0.0.0.0", 9000),
    ("[::1]:8000", "::1", 8000), ("localhost:0", "localhost", 0)])
def test_web_endpoint_parsing(text: str, host: str, port: int) -> None:
    assert parse_endpoint(text) == Endpoint(host, port)


@pytest.mark.parametrize("text", ["mission.yaml", "host:port", "70000", ":-1"])
def test_bad_web_endpoints_say_what_is_wanted(text: str) -> None:
    with pytest.raises(ValueError, match="--web"):
        parse_endpoint(text)


def test_fly_with_a_bad_web_address_is_bad_input_before_anything_flies(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mission = write_mission(tmp_path, BARRIER3.format(duration=10))
    for value, says in (("mission.yaml", "--web wants [HOST:]PORT"),
                        ("70000", "port 70000 is not in 0..65535")):
        code = run_fly(fly_args(mission, tmp_path / "out", web=value,
                                sim_ports=free_port_bases(3)))
        assert code == EXIT_BAD_INPUT and says in capsys.readouterr().err
    with socket.socket() as taken:  # a port another program holds
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = run_fly(fly_args(mission, tmp_path / "out2", web=f"127.0.0.1:{port}",
                                sim_ports=free_port_bases(3)))
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT and f"--web: cannot listen on 127.0.0.1:{port}" in err
    assert not (tmp_path / "out2" / "sim-bridge.log").exists()  # no simulator was started


def test_with_no_page_open_the_covered_ground_keeps_up() -> None:
    """The first page to open must not make the control loop take in the whole run's
    footprints at once: with no client the server takes them in as they come."""
    from fake_px4 import run_session
    from web_fleet import moving_fleet

    session, vehicles = moving_fleet()
    run_session(session, vehicles, 300.0)  # a whole flight logged, nothing taken in yet
    feed = SessionFeed(session, lambda: 0.0)
    assert feed.coverage.version == 0

    async def scenario() -> None:
        advanced = asyncio.Event()
        advance = feed.advance

        def advance_and_say() -> None:
            advance()
            advanced.set()

        feed.advance = advance_and_say  # type: ignore[method-assign]
        server = WebServer(feed, Endpoint("127.0.0.1", 0), tiles=None)
        await server.start()
        try:
            await asyncio.wait_for(advanced.wait(), WAIT_S)
            assert feed.coverage.version > 0
            assert server.published == 0  # no state was built: nobody asked
        finally:
            await server.close()

    run(scenario())
    assert feed.coverage.covered_m2 > 100.0


def test_fly_off_loopback_prints_its_token_on_the_terminal_and_in_fly_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mission = write_mission(tmp_path, BARRIER3.format(duration=5))
    out = tmp_path / "out"
    code = run_fly(fly_args(mission, out, speed="max", web="0.0.0.0:0",
                            sim_ports=free_port_bases(3)))
    assert code == 0
    err = capsys.readouterr().err
    m = re.search(r"web view: http://127\.0\.0\.1:(\d+)/\?token=([\w-]{24})", err)
    assert m, err
    assert f"web view: http://127.0.0.1:{m[1]}/?token={m[2]}" in (out / "fly.log").read_text()
    # a fresh token each run
    code = run_fly(fly_args(mission, tmp_path / "out2", speed="max", web="0.0.0.0:0",
                            sim_ports=free_port_bases(3)))
    again = re.search(r"\?token=([\w-]{24})", capsys.readouterr().err)
    assert code == 0 and again and again[1] != m[2]
