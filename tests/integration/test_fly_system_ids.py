"""Vehicles are named by their MAVLink system ids, whatever they are: PX4's start.sh
SYSID_BASE=21 (here `sim-bridge --sysid-base 21`) flies the same as ids 1..3, and every output
says 21, 22, 23."""

from __future__ import annotations

import numpy as np
import pytest
from test_fly_helpers import (
    MISSIONS,
    fly_args,
    free_port_bases,
    read_summary,
    sim_bridge_child,
    spawn_file,
    stop,
)

from gcs_swarm.fly import run_fly

pytestmark = pytest.mark.integration


def _fly(tmp_path, name: str, sysid_base: int):
    text = (MISSIONS / "sitl-crop-field.yaml").read_text().replace("duration: 190",
                                                                   "duration: 30")
    mission = tmp_path / "crop-30.yaml"
    mission.write_text(text)
    api, remote = free_port_bases(3)
    sim = sim_bridge_child(3, "max", (api, remote), "--lockstep", "--sysid-base",
                           str(sysid_base), "--spawn", spawn_file(tmp_path))
    out = tmp_path / name
    try:
        code = run_fly(fly_args(mission, out, speed="max", lockstep=True, connect=[
            f"udpin://127.0.0.1:{remote + i}" for i in range(3)]))
    finally:
        stop(sim)
    return code, out


def test_system_ids_21_to_23_fly_as_1_to_3_and_every_output_names_them(tmp_path) -> None:
    code_1, out_1 = _fly(tmp_path, "ids-1", 1)
    code_21, out_21 = _fly(tmp_path, "ids-21", 21)
    assert code_1 == code_21 and code_21 in (0, 1)  # 30 s is the deadline: a prefix
    # lockstep and the same seed: the same flight, row for row, with the ids shifted by 20
    a = np.loadtxt(out_1 / "trajectory.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(out_21 / "trajectory.csv", delimiter=",", skiprows=1)
    assert sorted(set(b[:, 1].astype(int))) == [21, 22, 23]
    assert a.shape == b.shape and len(a) > 3 * 20 * 20  # 3 vehicles, >= 20 s of task, 20 Hz
    assert np.array_equal(a[:, 1] + 20, b[:, 1])
    assert np.array_equal(np.delete(a, 1, axis=1), np.delete(b, 1, axis=1))
    s1, s21 = read_summary(out_1), read_summary(out_21)
    assert s21["vehicles_lost"] == [] and s21["vehicles_dropped"] == []
    assert sorted(s21["distance_flown_m"]) == ["21", "22", "23"]
    assert [s21["distance_flown_m"][str(k + 20)] for k in (1, 2, 3)] == \
        [s1["distance_flown_m"][str(k)] for k in (1, 2, 3)]
    for key in ("coverage_fraction", "min_separation_flight_m", "max_speed_mps"):
        assert s21[key] == s1[key], key
    # the mission frame is placed at the lowest id's home, and the log says so
    assert s21["mission_origin"]["source"] == "vehicle 21's home"
    assert any("connected: vehicles [21, 22, 23]" in e for e in s21["events"])
    log = (out_21 / "fly.log").read_text()
    assert "vehicle 21" in log and "vehicle 1 " not in log
