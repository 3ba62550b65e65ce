"""The paper's crop field on real PX4 v1.16 SITL (3 SIH instances 5 m apart, `gcs-swarm fly
--connect`) in each setpoint form: it completes, the ground under a 3.0 m square camera
footprint is covered (>= 0.99 of the field, from trajectory.csv), the vehicles keep d_c apart
after take-off and fly no faster than u_max allows.

The flights run two at a time, each in a network namespace of its own (PX4 runs on the wall
clock: 3 x 4 minutes one after the other would be most of CI's PX4 budget). Not all three at
once: nine PX4 instances on a 2-core machine starved one of CPU until its own estimator lost
its baro and compass data ("Preflight Fail: No valid data from Baro 0", then "Failsafe: blind
land" in PX4's log), which is the machine failing, not the coordinator. The attitude form's
instances have system ids 21-23 (PX4 start.sh's SYSID_BASE): the same flight, and every
output names them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from crop_field import FORMS, SPACING_M, task_coverage, write_mission
from sitl import Netns, check_sitl_dir, fly_argv, px4_urls, sitl_dir_from_env

pytestmark = [pytest.mark.px4, pytest.mark.timeout(1200)]

D_C_M = 0.5  # the crop field's collision distance
#: u_max 3.5 m/s (the mission's bound) plus PX4's velocity-loop overshoot at a strip step
#: (the issue's acceptance figure)
MAX_SPEED_M_S = 3.6
SYSID_BASE = {"attitude": 21}
FLIGHT_WALL_S = 900.0  # 206 s of mission on the wall clock, plus start-up, two at once
FLIGHTS_AT_ONCE = 2  # six PX4 instances on 2 cores (see the module docstring)


def _fly_forms(sitl: Path, forms: tuple[str, ...], tmp_path_factory: pytest.TempPathFactory
               ) -> dict[str, tuple[int, Path]]:
    """Fly ``forms`` at once, each with 3 PX4 instances in its own network namespace;
    every instance is stopped before this returns."""
    spaces: dict[str, Netns] = {}
    try:
        procs = {}
        for form in forms:
            ns = spaces[form] = Netns(tmp_path_factory.mktemp(f"px4-{form}"))
            ns.start_px4(sitl.resolve(), 3, spacing_m=SPACING_M, sysid_base=SYSID_BASE.get(form))
        for form, ns in spaces.items():
            procs[form] = ns.popen(fly_argv(write_mission(ns.work, form), ns.work / "out",
                                            px4_urls(3), "--quiet"),
                                   stderr=(ns.work / "fly.stderr").open("w"))
        done = {}
        for form, proc in procs.items():
            proc.communicate(timeout=FLIGHT_WALL_S)
            done[form] = (proc.returncode, spaces[form].work / "out")
        return done
    finally:
        for ns in spaces.values():
            ns.close()


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, Path]]:
    """form -> (fly's exit status, output folder), flown `FLIGHTS_AT_ONCE` at a time."""
    sitl = sitl_dir_from_env()
    if sitl is None:
        pytest.skip("real PX4 SITL not configured")
    assert check_sitl_dir(sitl) is None, check_sitl_dir(sitl)
    if os.geteuid() != 0:
        pytest.skip("needs root for unshare -n / mount (a private network namespace)")
    done: dict[str, tuple[int, Path]] = {}
    for k in range(0, len(FORMS), FLIGHTS_AT_ONCE):
        done |= _fly_forms(sitl, tuple(FORMS[k:k + FLIGHTS_AT_ONCE]), tmp_path_factory)
    return done


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("form", FORMS)
def test_crop_field_on_px4_is_covered_in_each_form(flights, form: str) -> None:
    code, out = flights[form]
    summary = _summary(out)
    assert code == 0 and summary["completed"], summary["events"][-8:]
    coverage = task_coverage(out)  # 3.0 m square footprint, north-up
    print(f"PX4 crop field, {form} form: coverage {coverage:.4f}, min separation "
          f"{summary['min_separation_flight_m']:.2f} m, max speed {summary['max_speed_mps']:.2f}"
          " m/s")
    assert coverage >= 0.99
    assert summary["min_separation_flight_m"] >= D_C_M  # over JOIN and RUN (after take-off)
    assert summary["max_speed_mps"] <= MAX_SPEED_M_S


def test_system_ids_21_to_23_are_named_in_every_output(flights) -> None:
    code, out = flights["attitude"]
    assert code == 0
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert sorted(set(data[:, 1].astype(int))) == [21, 22, 23]
    summary = _summary(out)
    assert summary["vehicles_lost"] == [] and summary["vehicles_dropped"] == []
    assert sorted(summary["distance_flown_m"]) == ["21", "22", "23"]
    assert any("connected: vehicles [21, 22, 23]" in e for e in summary["events"])
    assert summary["mission_origin"]["source"] == "vehicle 21's home"


def test_attitude_and_thrust_plots_get_px4s_streams(flights) -> None:
    """fly asks for ATTITUDE and ATTITUDE_TARGET at 5 Hz (flight.tlog's attitude and thrust
    figures): PX4 sends both, in every mode, over the whole flight (4 Hz allows for the
    streams' phase at the ends)."""
    from gcs_swarm.output.tlog_reader import read_flight_attitude

    code, out = flights["velocity"]
    assert code == 0
    events = _summary(out)["events"]
    start = next(float(e.split()[0]) for e in events if e.endswith("phase run"))
    end = next(float(e.split()[0]) for e in events if e.endswith("phase end"))
    flight = read_flight_attitude(out / "flight.tlog")
    for sid in (1, 2, 3):
        att, thrust = flight.attitude[sid], flight.thrust[sid]
        assert thrust.source == "ATTITUDE_TARGET"  # PX4's own, not what fly sent
        for t_s in (att.t_s, thrust.t_s):
            assert len(t_s) >= 4.0 * (end - start), sid
            assert np.diff(t_s).max() < 1.0, sid  # no hole in the plots
    assert (out / "attitude.png").exists() and (out / "thrust.png").exists()
