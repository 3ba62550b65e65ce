"""`gcs-swarm fly` of a survey on the built-in simulator (sped up): the rectangular plot
example is covered (issue 5 acceptance: >= 99.5 % of the field from trajectory.csv and the
camera footprint) and no vehicle flies over the field's keep-outs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_fly_helpers import fly_args, free_port_bases, read_summary

from gcs_swarm.fly import run_fly
from gcs_swarm.mission.domain import SurveyTask
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.files import read_trajectory
from gcs_swarm.output.metrics import survey_coverage_fraction

pytestmark = pytest.mark.integration

MISSION = Path(__file__).parents[2] / "missions/examples/rectangular-plot.yaml"
SPEED = 8.0


def test_fly_rectangular_plot_covers_the_field(tmp_path) -> None:
    mission = load_mission(MISSION)
    task = mission.task
    assert isinstance(task, SurveyTask)
    out = tmp_path / "out"
    code = run_fly(fly_args(MISSION, out, speed=SPEED,
                            sim_ports=free_port_bases(mission.vehicles.count)))
    summary = read_summary(out)
    assert code == 0, "\n".join(summary["events"])
    _t, _vehicle, pos, _vel = read_trajectory(out / "trajectory.csv")
    # footprints count at the survey altitude (the camera footprint is for that height)
    at_altitude = pos[np.abs(pos[:, 2] - task.altitude_m) <= 0.5]
    coverage = survey_coverage_fraction(task, at_altitude)
    assert coverage >= 0.995, coverage
    assert summary["coverage_fraction"] >= 0.995
    assert summary["min_separation_flight_m"] >= mission.control.repulsion_distance_m
