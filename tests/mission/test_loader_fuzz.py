"""Property-based fuzz of the mission loader: any mutation of a valid mission (a value replaced
by one of another type or an absurd size, a key deleted or misspelt, a list emptied or grown)
either loads or is refused with a MissionError that names the file, never another exception;
so `check`, `plan`, `simulate` and `fly` print a located message and exit 2, not a traceback.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.loader import load_mission

REPO = Path(__file__).resolve().parents[2]
SEEDS = [REPO / "missions" / "paper" / f for f in (
    "case1-barrier-linear.yaml", "case3-sweep-linear.yaml", "case4-sweep-bounded.yaml",
    "case5-failures.yaml", "sitl-crop-field.yaml", "sitl-crop-field-survey.yaml")]
DOCS = {p.name: yaml.safe_load(p.read_text()) for p in SEEDS}

# what a user might type anywhere: wrong types, huge, tiny, negative, non-finite, text
ODD_VALUES = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([0, -1, 1e-300, 1e300, 1e308, -1e308, math.inf, -math.inf, math.nan,
                     2**63, 0.5, 90.0000001, 180.5, 1e9]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20), st.sampled_from(["", "max", "auto", "1e3", "0x10", "nan", "yes"]),
    st.lists(st.floats(-1e6, 1e6), max_size=4),
    st.lists(st.lists(st.floats(-1e4, 1e4), min_size=0, max_size=4), max_size=5),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path (dict keys and list indices) of a parsed document."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _mutate(doc: Any, path: tuple, action: str, value: Any) -> Any:
    """A deep copy of doc with the node at ``path`` replaced, deleted, renamed or grown."""
    doc = yaml.safe_load(yaml.safe_dump(doc))
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if action == "replace":
        parent[key] = value
    elif action == "delete":
        del parent[key]
    elif action == "rename" and isinstance(parent, dict):
        parent[f"{key}x"] = parent.pop(key)
    elif action == "grow" and isinstance(parent[key], list):
        parent[key] = parent[key] * 50
    elif action == "empty":
        parent[key] = type(parent[key])() if isinstance(parent[key], list | dict) else ""
    return doc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(st.sampled_from(sorted(DOCS)), st.data(),
       st.sampled_from(["replace", "replace", "replace", "delete", "rename", "grow", "empty"]),
       ODD_VALUES)
def test_a_mutated_mission_loads_or_is_refused_with_a_located_error(
        tmp_path_factory: pytest.TempPathFactory, name: str, data: st.DataObject, action: str,
        value: Any) -> None:
    doc = DOCS[name]
    path = data.draw(st.sampled_from(_paths(doc)), label="path")
    mutated = _mutate(doc, path, action, value)
    folder = tmp_path_factory.mktemp("fuzz")
    mission = folder / name
    try:
        text = yaml.safe_dump(mutated, allow_unicode=True)
    except (yaml.YAMLError, ValueError):
        return
    mission.write_text(text, encoding="utf-8")
    try:
        load_mission(mission)
    except MissionError as exc:
        assert str(exc).startswith(str(mission)), exc  # the file named first
        assert "Traceback" not in str(exc)
