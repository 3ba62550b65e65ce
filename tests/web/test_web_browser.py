"""The live page in a real browser: Debian's chromium (headless), driven by Selenium through
chromium-driver, against a real `gcs-swarm fly --web` run of a geodetic survey on the built-in
simulator (lockstep, --speed 2).

The page loads with no console error and no request to any host but the run's (offline: the
tile host does not resolve, so the page gets a plain background), draws one marker per
vehicle where the vehicle's own GLOBAL_POSITION_INT says it was (within 0.5 m), its covered
ground grows, and "Land vehicle 2" + Confirm lands vehicle 2 (COMMAND_LONG MAV_CMD_NAV_LAND
and its COMMAND_ACK in the tlog, vehicle 2 disarms) while the others finish the survey.
Skipped, saying why, where chromium, chromium-driver or selenium are missing (.ci/run installs
them).
"""

from __future__ import annotations

import json
import re
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pymap3d
import pytest
from pymavlink import mavutil
from test_fly_helpers import fly_args, fly_child, free_port_bases, stop

from gcs_swarm.mavlink import dialect  # noqa: F401  (MAVLink 2 before mavutil reads a tlog)

pytestmark = pytest.mark.integration

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
if CHROMIUM is None or CHROMEDRIVER is None:
    pytest.skip("needs Debian's chromium and chromium-driver (apt-get install chromium "
                "chromium-driver; .ci/run does)", allow_module_level=True)
webdriver = pytest.importorskip("selenium.webdriver", reason="needs selenium (the [test] extra)")
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

#: a 30 x 24 m field just north-east of PX4's default origin; lanes east-west; 3 x 6 m x 0.8
#: per lane: two lanes, about 60 s of task
MISSION = """\
name: web-plot
frame: geodetic
origin: {lat: 47.397742, lon: 8.545594, alt: 488}
seed: 3
duration: 200
vehicles:
  count: 3
  initial_positions: [[0, -6, 0], [5, -6, 0], [10, -6, 0]]
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 20.0
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 20
  setpoint: velocity
task:
  survey:
    field: [[47.397742, 8.545594], [47.397742, 8.545992], [47.397958, 8.545992],
            [47.397958, 8.545594]]
    altitude: 5
    camera: {footprint: 6}
    side_overlap: 0.2
    heading: 90
    speed: 1.5
end_action: land
"""
ORIGIN = (47.397742, 8.545594, 488.0)
N_VEHICLES = 3
#: the issue's bound between a marker and the vehicle's telemetry
MARKER_TOL_M = 0.5
#: a tile host that never resolves (RFC 2606's .invalid): the run is offline whatever the
#: machine's network, and the page must not ask for it
OFFLINE_TILES = "https://tiles.invalid/{z}/{x}/{y}.png"
MAV_CMD_NAV_LAND = 21
MAV_RESULT_ACCEPTED = 0
MAV_MODE_FLAG_SAFETY_ARMED = 128
START_WAIT_S = 120.0  # wall seconds for fly to start and the task to run (slow CI machines)
FLY_WAIT_S = 300.0  # wall seconds for the whole run (~45 s here at --speed 2)

#: what the test reads of the page, in one synchronous call: the state's time, each
#: marker's position with the boot time of the telemetry it shows, the ground drawn covered
SAMPLE_JS = """
const p = window.gcsSwarm;
if (!p || !p.state) return null;
return {t_s: p.state.t_s, phase: p.state.phase, covered_m2: p.coveredAreaDrawnM2 || 0,
        markers: Object.keys(p.markers).length,
        vehicles: p.state.vehicles.map(v => ({id: v.sys_id, status: v.status, armed: v.armed,
            boot_ms: v.position_boot_ms, latlng: p.markerLatLng(v.sys_id)}))};
"""


def _chromium(profile: Path) -> Any:
    opts = webdriver.ChromeOptions()
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={profile}", "--window-size=1280,860"):
        opts.add_argument(flag)
    opts.binary_location = CHROMIUM
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def _wait_file_line(path: Path, pattern: str, proc: Any, timeout_s: float) -> re.Match[str]:
    """The first match of ``pattern`` in the file fly keeps writing (or fly's exit)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            m = re.search(pattern, path.read_text())
            if m:
                return m
        if proc.poll() is not None:
            raise AssertionError(f"fly exited {proc.returncode}: {proc.stderr.read()}")
        time.sleep(0.1)  # (polling a file: the condition is the line)
    raise AssertionError(f"{pattern!r} not in {path} within {timeout_s} s")


def _until(driver: Any, what: Callable[[Any], Any], timeout_s: float, message: str) -> Any:
    return WebDriverWait(driver, timeout_s, poll_frequency=0.1).until(what, message)


def _global_positions(tlog: Path) -> dict[int, np.ndarray]:
    """Per system id: GLOBAL_POSITION_INT rows (time_boot_ms, lat deg, lon deg) in order."""
    rows: dict[int, list[tuple[float, float, float]]] = {}
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        rows.setdefault(m.get_srcSystem(), []).append(
            (m.time_boot_ms, m.lat * 1e-7, m.lon * 1e-7))
    return {sid: np.array(r) for sid, r in rows.items()}


def _tlog_messages(tlog: Path, types: list[str]) -> list[Any]:
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    out = []
    while (m := log.recv_match(type=types)) is not None:
        out.append(m)
    return out


def test_live_page_in_chromium_draws_the_run_and_lands_vehicle_2(tmp_path: Path) -> None:
    mission = tmp_path / "web-plot.yaml"
    mission.write_text(MISSION)
    out = tmp_path / "out"
    proc = fly_child(fly_args(mission, out, speed=2.0, sim_ports=free_port_bases(N_VEHICLES),
                              web="127.0.0.1:0", web_tiles=OFFLINE_TILES))
    driver = None
    samples: list[dict[str, Any]] = []
    try:
        url = _wait_file_line(out / "fly.log", r"web view: (http://\S+)", proc, 60.0).group(1)
        assert urlsplit(url).hostname == "127.0.0.1"
        driver = _chromium(tmp_path / "profile")
        driver.get(url)
        first = _until(driver, lambda d: (s := d.execute_script(SAMPLE_JS)) and s["phase"] == "run"
                       and s["markers"] == N_VEHICLES and s["covered_m2"] > 0 and s,
                       START_WAIT_S, "the page never showed the task with 3 markers")
        samples.append(first)
        # a sample every mission second for 8 s of the task: markers move, ground grows
        for _ in range(8):
            t0 = samples[-1]["t_s"]
            samples.append(_until(driver, lambda d, t0=t0: (s := d.execute_script(SAMPLE_JS))
                                  and s["t_s"] >= t0 + 1.0 and s, 30.0, "the page froze"))
        assert all(s["markers"] == N_VEHICLES for s in samples)
        covered = [s["covered_m2"] for s in samples]
        assert all(np.diff(covered) >= 0) and covered[-1] > covered[0] + 20.0, covered
        assert driver.find_element(By.CLASS_NAME, "leaflet-control-scale-line").text.endswith("m")
        assert not driver.find_elements(By.CLASS_NAME, "leaflet-tile")  # plain background

        # the operator lands vehicle 2 from its card, and confirms
        driver.find_element(By.ID, "land-2").click()
        dialog = driver.find_element(By.ID, "confirm")
        _until(driver, lambda d: dialog.is_displayed(), 5.0, "no confirmation dialog")
        assert driver.find_element(By.ID, "confirm-text").text == "Land vehicle 2?"
        driver.find_element(By.ID, "confirm-yes").click()
        reply = _until(driver, lambda d: d.execute_script(
            "return window.gcsSwarm.replies.find(r => r.text.startsWith('land vehicle 2'))"),
            30.0, "no reply to the land command")
        assert reply["accepted"] and reply["text"] == "land vehicle 2: done"
        assert driver.find_element(By.ID, "reply").text == "land vehicle 2: done"
        landed = _until(driver, lambda d: (s := d.execute_script(SAMPLE_JS)) and any(
            v["id"] == 2 and v["status"] == "landed" and not v["armed"] for v in s["vehicles"])
            and s, 120.0, "vehicle 2 never showed landed and disarmed")
        others = {v["id"]: v["status"] for v in landed["vehicles"] if v["id"] != 2}
        assert landed["phase"] == "run" and others == {1: "flying", 3: "flying"}
        samples.append(landed)
        driver.save_screenshot(str(tmp_path / "page.png"))

        # the page asked nothing of any host but the run's, and logged no error
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == [], errors
        assert driver.execute_script("return window.gcsSwarm.errors") == []
        hosts = set()
        for entry in driver.get_log("performance"):
            msg = json.loads(entry["message"])["message"]
            if msg["method"] in ("Network.requestWillBeSent", "Network.webSocketCreated"):
                req_url = msg["params"].get("request", {}).get("url") or msg["params"]["url"]
                parts = urlsplit(req_url)
                if parts.scheme in ("http", "https", "ws", "wss"):
                    hosts.add(parts.hostname)
        assert hosts == {"127.0.0.1"}, hosts
        code = proc.wait(FLY_WAIT_S)
        assert code == 0, proc.stderr.read() if proc.stderr else ""
    finally:
        if driver is not None:
            driver.quit()
        stop(proc)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()

    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["vehicles_released"] == [2]
    assert summary["vehicles_lost"] == []
    tlog = out / "flight.tlog"
    # every marker where the vehicle's own GLOBAL_POSITION_INT (5 Hz) put it at the boot time
    # of the telemetry the page showed (linear in between: at 3.5 m/s and <= 0.5 m/s^2 of
    # manoeuvre, a few mm off)
    gpi = _global_positions(tlog)
    checked = 0
    for s in samples:
        for v in s["vehicles"]:
            if v["latlng"] is None or v["boot_ms"] is None:
                continue
            rows = gpi[v["id"]]
            lat = np.interp(v["boot_ms"], rows[:, 0], rows[:, 1])
            lon = np.interp(v["boot_ms"], rows[:, 0], rows[:, 2])
            e, n, _ = pymap3d.geodetic2enu(v["latlng"][0], v["latlng"][1], 0.0, lat, lon, 0.0)
            assert np.hypot(e, n) <= MARKER_TOL_M, (v, lat, lon)
            checked += 1
    assert checked >= N_VEHICLES * 9
    # the land went out as MAV_CMD_NAV_LAND to vehicle 2, which acknowledged it, then disarmed
    msgs = _tlog_messages(tlog, ["COMMAND_LONG", "COMMAND_ACK", "HEARTBEAT"])
    land = [k for k, m in enumerate(msgs) if m.get_type() == "COMMAND_LONG"
            and m.command == MAV_CMD_NAV_LAND and m.target_system == 2]
    assert land, "no NAV_LAND to vehicle 2 in the tlog"
    after = msgs[land[0]:]
    assert any(m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == 2
               and m.command == MAV_CMD_NAV_LAND and m.result == MAV_RESULT_ACCEPTED
               for m in after)
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 2
               and not m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED for m in after)
    # the others flew on: NAV_LAND reached them only at the end of the task (the mission's
    # end action), after vehicle 2 had disarmed
    others_land = [k for k, m in enumerate(msgs) if m.get_type() == "COMMAND_LONG"
                   and m.command == MAV_CMD_NAV_LAND and m.target_system in (1, 3)]
    disarmed_2 = next(k for k, m in enumerate(msgs) if k > land[0]
                      and m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 2
                      and not m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
    assert others_land and min(others_land) > disarmed_2
