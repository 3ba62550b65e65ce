"""Issue 16: the Fields2Cover comparison holds in both frames, and the README's table is what
`gcs-swarm plan` prints for missions/fields2cover/*.yaml (the field in ENU metres, and the same
field in latitude/longitude, whose conversion leaves ~0.01 mm of round-off)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from gcs_swarm.survey.plan_command import run_plan

ROOT = Path(__file__).parents[2]
MISSIONS = ROOT / "missions" / "fields2cover"
# (mission, Fields2Cover's figures measured by issue 5's author: boustrophedon route,
# Dubins turns r = 2 m; None where the issue gives none)
CASES = [
    ("rectangle-32x40", {"lanes": 4, "turns": 3, "swath_m": 160.0, "path_m": 190.85}),
    ("l-field", {"lanes": 6, "turns": None, "swath_m": 270.0, "path_m": None}),
]


def _planned(name: str, tmp_path: Path) -> dict:
    out = tmp_path / name
    assert run_plan(str(MISSIONS / f"{name}.yaml"), str(out), quiet=True) == 0
    return json.loads((out / "plan.geojson").read_text())["properties"]


def _readme_rows() -> list[list[str]]:
    """The gcs-swarm rows of the README's Fields2Cover table, cells stripped."""
    rows = []
    for line in (ROOT / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[1].startswith("gcs-swarm"):
            rows.append(cells)
    return rows


@pytest.mark.parametrize(("name", "f2c"), CASES)
def test_same_lanes_and_path_in_both_frames_and_not_worse_than_fields2cover(
        name, f2c, tmp_path) -> None:
    local = _planned(name, tmp_path)
    geo = _planned(f"{name}-geodetic", tmp_path)
    assert geo["lane_count"] == local["lane_count"]
    assert geo["turn_count"] == local["turn_count"]
    # issue 16 acceptance: the same path within 1 %
    assert geo["path_length_m"] == pytest.approx(local["path_length_m"], rel=0.01)
    assert geo["swath_length_m"] == pytest.approx(local["swath_length_m"], rel=0.01)
    for props in (local, geo):
        assert props["uncovered_m2"] == pytest.approx(0.0, abs=1e-6 * 3600.0)  # 1e-6 of area
        assert props["lane_count"] <= f2c["lanes"]
        assert props["swath_length_m"] <= f2c["swath_m"]
        if f2c["turns"] is not None:
            assert props["turn_count"] <= f2c["turns"]
        if f2c["path_m"] is not None:
            assert props["path_length_m"] <= f2c["path_m"]


def test_readme_table_is_what_plan_gives(tmp_path) -> None:
    rows = _readme_rows()
    names = [f"{name}{suffix}" for name, _ in CASES for suffix in ("", "-geodetic")]
    assert len(rows) == len(names)
    for row, name in zip(rows, names, strict=True):
        props = _planned(name, tmp_path)
        assert ("latitude" in row[1]) == name.endswith("-geodetic"), row
        assert row[2:] == [str(props["lane_count"]), str(props["turn_count"]),
                           f"{props['swath_length_m']:.1f} m",
                           f"{props['path_length_m']:.1f} m"], (name, row)
    # and the table names the command that produced it
    assert re.search(r"gcs-swarm plan missions/fields2cover/", (ROOT / "README.md").read_text())
