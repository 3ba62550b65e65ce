"""`run_fly` bad input: a clear one-line message and exit code 2, fast, no traceback."""

from __future__ import annotations

import argparse
import socket
import time
from pathlib import Path

import pytest

from gcs_swarm.fly import run_fly

MISSION = str(Path(__file__).parents[2] / "missions/paper/case2-barrier-bounded.yaml")


def _args(tmp_path: Path, **kw) -> argparse.Namespace:
    base = {"mission": MISSION, "out": str(tmp_path), "connect": None, "speed": 1.0,
            "signing_key": None, "quiet": True}
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.parametrize(
    ("kw", "needle"),
    [({"connect": ["udpin://0.0.0.0"]}, "must look like"),
     ({"connect": ["carrier-pigeon://x:1"]}, "unknown scheme"),
     ({"connect": ["udpin://0.0.0.0:14540"], "signing_key": "abc"}, "signing key"),
     ({"mission": "/nonexistent/mission.yaml"}, "mission.yaml")],
)
def test_bad_input_exits_2_with_a_message(tmp_path, capsys, kw, needle) -> None:
    assert run_fly(_args(tmp_path, **kw)) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


@pytest.mark.integration
def test_unreachable_vehicles_exit_1_within_the_connect_timeout(tmp_path, capsys) -> None:
    from test_fly_helpers import BARRIER3, free_port_bases, write_mission

    mission = write_mission(tmp_path, BARRIER3.format(duration=5))
    nobody = free_port_bases(1)[0]
    t0 = time.monotonic()
    code = run_fly(_args(tmp_path, mission=str(mission), connect=[f"udpout://127.0.0.1:{nobody}"],
                         connect_timeout_s=2.0))
    assert code == 1
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    assert "only 0 of 3 vehicles ready within 2 s" in err and "Traceback" not in err


@pytest.mark.integration
def test_builtin_simulator_port_taken_is_a_clear_error(tmp_path, capsys) -> None:
    from test_fly_helpers import BARRIER3, free_port_bases, write_mission

    mission = write_mission(tmp_path, BARRIER3.format(duration=5))
    api, remote = free_port_bases(3)
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", api + 1))  # vehicle 2's own port
    try:
        code = run_fly(_args(tmp_path, mission=str(mission), sim_ports=(api, remote)))
    finally:
        taken.close()
    assert code == 1
    err = capsys.readouterr().err
    assert "built-in simulator exited" in err and "Traceback" not in err


@pytest.mark.integration
def test_duplicate_system_ids_exit_2(tmp_path, capsys) -> None:
    from test_fly_helpers import BARRIER3, free_port_bases, sim_bridge_child, stop, write_mission

    mission = write_mission(tmp_path, BARRIER3.format(duration=5))
    a, b = free_port_bases(1), free_port_bases(1)
    sims = [sim_bridge_child(1, 5.0, a), sim_bridge_child(1, 5.0, b)]  # both system id 1
    try:
        code = run_fly(_args(tmp_path, mission=str(mission), speed=5.0, connect_timeout_s=5.0,
                             connect=[f"udpin://127.0.0.1:{a[1]}", f"udpin://127.0.0.1:{b[1]}"]))
    finally:
        for s in sims:
            stop(s)
    assert code == 2
    err = capsys.readouterr().err
    assert "duplicate system id 1" in err and "Traceback" not in err
