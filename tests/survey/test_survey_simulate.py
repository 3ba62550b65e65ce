"""`gcs-swarm simulate` of the example fields (issue 5 acceptance, kinematic part).

Each run's trajectory.csv must show: ground coverage >= 99.5 % of the field minus exclusions
(north-up square footprints, `survey_coverage_fraction`), no uncovered gap wider than 0.5 m
on a 0.1 m grid, and, once the team has joined F(0), no vehicle over an exclusion zone or an
obstacle's inflated outline. The same with one vehicle killed mid-survey (re-planned lanes).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from survey_checks import EXAMPLES, check_survey_flight, with_failure


def run_simulate(mission: Path, out: Path) -> dict:
    proc = subprocess.run([sys.executable, "-m", "gcs_swarm.cli", "simulate", str(mission),
                           "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("name", ["rectangular-plot", "irregular-field"])
def test_simulated_survey_covers_the_field_safely(name, tmp_path) -> None:
    mission = EXAMPLES / f"{name}.yaml"
    summary = run_simulate(mission, tmp_path / "out")
    assert summary["completed"] is True
    result = check_survey_flight(mission, tmp_path / "out", summary)
    assert result["gap_m"] <= 0.5, result


@pytest.mark.parametrize(("name", "kill_at_s"), [("rectangular-plot", 60.0),
                                                 ("irregular-field", 200.0)])
def test_simulated_survey_with_a_vehicle_lost_is_replanned_and_covers(name, kill_at_s,
                                                                       tmp_path) -> None:
    mission = with_failure(name, tmp_path, vehicle=2, kill_at_s=kill_at_s)
    summary = run_simulate(mission, tmp_path / "out")
    assert summary["vehicles_lost"]
    # finished: the re-planned path is longer than the mission's duration allowed for
    assert summary["completed"] is True
    result = check_survey_flight(mission, tmp_path / "out", summary)
    assert result["gap_m"] <= 0.5, result
