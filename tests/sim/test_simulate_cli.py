"""`gcs-swarm simulate` end to end: the output contract of DESIGN.md."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from gcs_swarm.output.files import TRAJECTORY_HEADER, read_trajectory

MISSION = Path(__file__).parents[2] / "missions" / "paper" / "case2-barrier-bounded.yaml"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs_swarm.cli", *args],
                          capture_output=True, text=True, timeout=300)


def test_simulate_writes_the_output_contract(tmp_path):
    out = tmp_path / "case2"
    proc = run_cli("simulate", str(MISSION), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("mission", "vehicles", "completed", "duration_s", "coverage_fraction",
                "min_separation_m", "max_speed_mps", "vehicles_lost", "final_cvt_error_m"):
        assert key in summary
    assert summary["vehicles"] == 20 and summary["completed"] is True
    assert summary["vehicles_lost"] == []
    assert summary["max_speed_mps"] <= 2.6
    assert summary["final_cvt_error_m"] < 0.01
    assert (out / "trajectory.csv").read_text().splitlines()[0] == TRAJECTORY_HEADER
    t, veh, pos, _vel = read_trajectory(out / "trajectory.csv")
    assert set(veh) == set(range(1, 21))
    assert t.max() == summary["duration_s"]
    final = pos[t == t.max()]
    np.testing.assert_allclose(final[:, 0], 20.0, atol=0.01)
    for png in ("trajectories_3d.png", "control_norms.png", "cost.png", "voronoi_cells.png"):
        assert (out / png).stat().st_size > 10_000, png


def test_simulate_is_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert run_cli("simulate", str(MISSION), "--out", str(d), "--quiet").returncode == 0
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()


def test_simulate_missing_file_is_exit_2_without_traceback(tmp_path):
    proc = run_cli("simulate", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "nope.yaml" in proc.stderr and "Traceback" not in proc.stderr


def test_simulate_a_survey_covers_the_crop_field(tmp_path):
    """The paper's section 8.3 field as a survey: 4 lanes flown by F(t), every point seen."""
    mission = MISSION.parent / "sitl-crop-field-survey.yaml"
    out = tmp_path / "survey"
    proc = run_cli("simulate", str(mission), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["coverage_fraction"] >= 0.995
    assert summary["max_speed_mps"] <= 3.5 + 1e-9
    assert summary["min_separation_m"] >= 0.5
