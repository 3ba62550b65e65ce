"""`gcs-swarm plan` on the example fields, as a user runs it."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

MISSIONS = Path(__file__).parents[2] / "missions"


@pytest.mark.parametrize("mission", ["examples/rectangular-plot.yaml",
                                     "examples/irregular-field.yaml",
                                     "paper/sitl-crop-field-survey.yaml"])
def test_plan_writes_png_geojson_and_summary(tmp_path, mission):
    out = tmp_path / "plan"
    proc = subprocess.run([sys.executable, "-m", "gcs_swarm.cli", "plan", str(MISSIONS / mission),
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "lanes" in proc.stdout and "energy / vehicle" in proc.stdout
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "plan.geojson").read_text())
    roles = {f["properties"]["role"] for f in doc["features"]}
    assert {"field", "path"} <= roles
    props = doc["properties"]
    assert props["footprint_width_m"] > 0 and props["altitude_m"] > 0
    lat, lon = props["origin"]["lat"], props["origin"]["lon"]
    path = next(f for f in doc["features"] if f["properties"]["role"] == "path")
    coords = path["geometry"]["coordinates"]
    assert path["geometry"]["type"] == "LineString" and len(coords) >= 2
    # WGS-84 lon/lat order, near the origin
    assert all(abs(c[0] - lon) < 0.01 and abs(c[1] - lat) < 0.01 for c in coords)


def test_plan_of_a_barrier_mission_is_bad_input(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gcs_swarm.cli", "plan",
                           str(MISSIONS / "paper/case2-barrier-bounded.yaml"), "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "survey" in proc.stderr and "Traceback" not in proc.stderr
