"""`run_fly` bad input: a clear one-line message and exit code 2, fast, no traceback."""

from __future__ import annotations

import argparse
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
