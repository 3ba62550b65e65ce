"""Fixtures of the integration tests: flights flown once per test session and shared."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from test_fly_helpers import ROOT, fly_args, free_port_bases

from gcs_swarm.fly import run_fly
from gcs_swarm.mission.loader import load_mission

MISSIONS = ROOT / "missions/paper"

#: (exit status, output directory, the mission file flown)
Flight = tuple[int, Path, Path]


@pytest.fixture(scope="session")
def reference_flight(tmp_path_factory: pytest.TempPathFactory
                     ) -> Callable[[str, str | None], Flight]:
    """``reference_flight(mission_name, form)``: a paper mission (with its setpoint form
    replaced by ``form`` unless None) flown once with `fly` on the built-in simulator at
    ``--speed max``; in lockstep its trajectory is the one any speed and load must give."""
    flights: dict[tuple[str, str | None], Flight] = {}

    def fly(mission_name: str, form: str | None) -> Flight:
        key = (mission_name, form)
        if key not in flights:
            tmp = tmp_path_factory.mktemp(f"ref-{Path(mission_name).stem}-{form}")
            text = (MISSIONS / mission_name).read_text()
            if form is not None:
                assert "setpoint: velocity" in text
                text = text.replace("setpoint: velocity", f"setpoint: {form}")
            mission = tmp / mission_name
            mission.write_text(text)
            count = load_mission(mission).vehicles.count
            out = tmp / "out"
            code = run_fly(fly_args(mission, out, speed="max",
                                    sim_ports=free_port_bases(count)))
            flights[key] = (code, out, mission)
        return flights[key]

    return fly
