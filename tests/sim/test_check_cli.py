"""`gcs-swarm check`: valid files pass, warnings are printed but do not fail."""

import shutil
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).parents[2] / "missions" / "examples"


def check(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs_swarm.cli", "check", str(path)],
                          capture_output=True, text=True, timeout=120)


def test_check_accepts_the_example_field():
    proc = check(EXAMPLES / "rectangular-plot.yaml")
    assert proc.returncode == 0, proc.stderr
    assert "ok" in proc.stdout and "warning" not in proc.stderr


def test_check_prints_the_battery_warning_with_its_line_and_still_passes(tmp_path):
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    mission = tmp_path / "examples" / "rectangular-plot.yaml"
    lines = mission.read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if line.strip().startswith("endurance:"))
    lines[row] = "  endurance: 30"
    mission.write_text("\n".join(lines) + "\n")
    proc = check(mission)
    assert proc.returncode == 0, proc.stderr
    assert f"warning: {mission}:" in proc.stderr
    assert "Traceback" not in proc.stderr
