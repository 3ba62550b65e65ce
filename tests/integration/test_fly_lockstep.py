"""Lockstep between `fly` and the simulator: the same seed gives byte-identical trajectories
at any speed-up and on a loaded machine, and a vehicle heard on two paths flies normally.

Each flight runs in its own child process on its own ports (so several fly at once); the
comparison is of the bytes of trajectory.csv, which hold every logged position and velocity."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_fly_helpers import (
    MISSIONS,
    fly_args,
    fly_child,
    footprint_coverage,
    free_port_bases,
    read_summary,
    sim_bridge_child,
    spawn_file,
    stop,
)

from gcs_swarm.fly import run_fly

pytestmark = pytest.mark.integration

D_C = 0.5  # the crop field's d_c (m)
FORMS = ["velocity", "position", "attitude"]
#: wall seconds a flight may take here, loaded (a 206 s mission at 1x, plus start-up; the
#: loaded-machine test's flights share two cores with each other and three busy processes)
FLIGHT_WALL_S = 900.0


def _crop_field(tmp: Path, form: str, duration_s: float | None = None) -> Path:
    text = (MISSIONS / "sitl-crop-field.yaml").read_text().replace(
        "setpoint: velocity", f"setpoint: {form}")
    if duration_s is not None:  # a prefix of the mission: its deadline ends the task
        assert "duration: 190" in text
        text = text.replace("duration: 190", f"duration: {duration_s:g}")
    path = tmp / f"crop-{form}-{duration_s}.yaml"
    path.write_text(text)
    return path


def _fly_all(runs: dict[str, tuple[Path, object, int]],
             tmp: Path) -> dict[str, tuple[int, Path]]:
    """Fly every (mission, speed, vehicle count) at once, each in its own process and ports;
    name -> (exit status, output directory)."""
    procs = {}
    for name, (mission, speed, count) in runs.items():
        out = tmp / name
        procs[name] = (fly_child(fly_args(mission, out, speed=speed,
                                          sim_ports=free_port_bases(count))), out)
    done = {}
    for name, (proc, out) in procs.items():
        try:
            _, stderr = proc.communicate(timeout=FLIGHT_WALL_S)  # (reads its pipes: no block)
        finally:
            stop(proc)
        if not (out / "summary.json").exists():  # say why, rather than a missing file later
            pytest.fail(f"{name}: exit {proc.returncode} without outputs: {stderr[-2000:]}")
        done[name] = (proc.returncode, out)
    return done


def test_trajectory_is_byte_identical_at_speed_1_10_and_max(tmp_path) -> None:
    """The crop field's first 15 s of task (take-off, join, the first strip) in each setpoint
    form, flown at 1x, 10x and as fast as possible at once: per form, the same bytes."""
    speeds = {"x1": 1.0, "x10": 10.0, "max": "max"}
    runs = {}
    for form in FORMS:  # a form's three flights at once (nine would start slower than the
        mission = _crop_field(tmp_path, form, duration_s=15)  # simulator's ready timeout)
        runs.update(_fly_all({f"{form}-{name}": (mission, speed, 3)
                              for name, speed in speeds.items()}, tmp_path))
    for form in FORMS:
        traj = {name: (tmp_path / f"{form}-{name}" / "trajectory.csv").read_bytes()
                for name in speeds}
        assert len(traj["max"].splitlines()) > 3 * 15 * 20, form  # 3 vehicles, 15 s, 20 Hz
        assert traj["x1"] == traj["max"] and traj["x10"] == traj["max"], form
        summaries = [read_summary(tmp_path / f"{form}-{name}") for name in speeds]
        assert [s["speed"] for s in summaries] == [1.0, 10.0, "max"]
        assert all(s["lockstep"] and s["setpoint_form"] == form for s in summaries)
    assert {code for code, _ in runs.values()} <= {0, 1}  # 15 s is the survey's deadline


def _busy(n: int) -> list[subprocess.Popen[bytes]]:
    """``n`` processes that each keep a core busy."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def _figures(out: Path) -> dict[str, object]:
    s = read_summary(out)
    return {k: s[k] for k in ("completed", "coverage_fraction", "min_separation_flight_m",
                              "max_speed_mps", "vehicles_lost", "duration_s")}


#: the missions of the loaded-machine test: (mission file, setpoint form or None, vehicles)
LOADED = [("sitl-crop-field.yaml", form, 3) for form in FORMS] + [("case5-failures.yaml", None, 9)]


@pytest.mark.timeout(1800)
def test_a_loaded_machine_flies_the_same_missions(tmp_path, reference_flight) -> None:
    """The crop field in each form and case 5, flown all at once beside three processes that
    keep both cores busy: each gives the trajectory its reference flight gave (flown
    without that load, test_fly_paper_missions.py), so the same coverage and separation."""
    refs = {f"{Path(m).stem}-{form}": (reference_flight(m, form), count)
            for m, form, count in LOADED}
    busy = _busy(3)
    try:
        runs = _fly_all({name: (mission, "max", count)
                         for name, ((_, _, mission), count) in refs.items()}, tmp_path)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    for name, ((code_ref, out_ref, _), _) in refs.items():
        code, out = runs[name]
        assert code == code_ref == 0, (name, read_summary(out)["events"][-5:])
        assert _figures(out) == _figures(out_ref), name
        traj = (out / "trajectory.csv").read_bytes()
        assert traj == (out_ref / "trajectory.csv").read_bytes(), name
        fig = _figures(out)
        assert fig["min_separation_flight_m"] >= D_C, name
        if name.startswith("sitl-crop-field"):  # covered (DESIGN.md's SITL case)
            data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
            assert footprint_coverage(data[:, 2:4], 32, 40) >= 0.99, name
        else:  # case 5: its four scheduled losses
            assert fig["vehicles_lost"] == [2, 5, 7, 9]


def test_vehicles_heard_on_two_paths_fly_normally(tmp_path) -> None:
    """Every vehicle of an external lockstep simulator is heard on two links (its API port
    and its GCS mirror port, as a second radio or mavlink-router would give): an alternate
    path each, the mission completes, and the outputs name each vehicle once."""
    mission = MISSIONS / "sitl-crop-field.yaml"
    text = mission.read_text().replace("duration: 190", "duration: 30")
    short = tmp_path / "crop-30.yaml"
    short.write_text(text)
    api, remote = free_port_bases(3)
    mirror_base, mirror_remote = free_port_bases(3)
    sim = sim_bridge_child(
        3, "max", (api, remote), "--lockstep", "--gcs-mirror", "--spawn", spawn_file(tmp_path),
        "--mirror-port-base", str(mirror_base), "--mirror-remote-port", str(mirror_remote))
    out = tmp_path / "out"
    try:
        code = run_fly(fly_args(short, out, speed="max", lockstep=True, connect=[
            f"udpin://127.0.0.1:{remote + i}" for i in range(3)] + [
            f"udpin://127.0.0.1:{mirror_remote}"]))
    finally:
        stop(sim)
    summary = read_summary(out)
    assert code in (0, 1), summary["events"]  # 30 s is the deadline: a prefix of the survey
    assert not any("duplicate" in e for e in summary["events"])
    assert summary["vehicles_lost"] == [] and summary["vehicles_dropped"] == []
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert sorted(set(data[:, 1].astype(int))) == [1, 2, 3]
    assert summary["min_separation_flight_m"] >= D_C
    # every vehicle was heard on both links: the mirror link's packets are in the tlog too
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    beats: dict[int, int] = {}
    while (m := log.recv_match(type="HEARTBEAT")) is not None:
        if m.get_srcSystem() in (1, 2, 3):
            beats[m.get_srcSystem()] = beats.get(m.get_srcSystem(), 0) + 1
    log.close()
    task_s = json.loads((out / "summary.json").read_text())["duration_s"]
    for sid in (1, 2, 3):  # 1 Hz on each of two links over the flight (> task time)
        assert beats.get(sid, 0) >= 2 * task_s, (sid, beats)


def test_free_running_simulator_that_stalls_slows_the_coordinator_instead_of_losing_it(
        tmp_path) -> None:
    """Without lockstep (``--connect`` to a free-running ``sim-bridge --speed 4``) the
    coordinator follows the vehicles' own time: a simulator frozen for 2 s of wall time
    (SIGSTOP; 8 s of mission time at 4x, more than twice the 3 s link timeout) loses no
    vehicle. (4x, not more: a free-running simulator cannot wait for a coordinator that the
    machine starves, and at K x a 1 s offboard-loss timeout is 1/K s of wall time.)"""
    import signal
    import time

    from test_fly_helpers import BARRIER3, wait_for_line, write_mission

    FREEZE_WALL_S = 2.0
    mission = write_mission(tmp_path, BARRIER3.format(duration=40))
    ports = free_port_bases(3)
    sim = sim_bridge_child(3, 4.0, ports)
    fly = None
    try:
        urls = [f"udpin://127.0.0.1:{ports[1] + i}" for i in range(3)]
        fly = fly_child(fly_args(mission, tmp_path / "out", connect=urls, speed=4.0,
                                 quiet=False))
        wait_for_line(fly, lambda s: "phase run" in s, timeout_s=120)
        sim.send_signal(signal.SIGSTOP)
        time.sleep(FREEZE_WALL_S)  # the fault injected is a freeze of this length, not a wait
        sim.send_signal(signal.SIGCONT)
        fly.wait(FLIGHT_WALL_S)
    finally:
        if fly is not None:
            stop(fly)
        stop(sim)
    summary = read_summary(tmp_path / "out")
    assert fly.returncode == 0, summary["events"]
    assert summary["vehicles_lost"] == [] and summary["vehicles_dropped"] == []
    assert summary["lockstep"] is False
