"""Loader behaviour beyond single-rule errors: the full key set, defaults, random starts, lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.domain import ExtrudedPolygon, PathTask, SweepTask, TrackingGains
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.mission.rules import random_box_positions
from gcs_swarm.mission.yaml_lines import parse_yaml_with_lines

TEAM = """\
vehicles:
  count: {count}
  initial_positions:
    random_box: {{min: [0, 0, 0], max: [4, 4, 2]{box_seed}}}
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 8.0
"""
BARRIER = """\
control: {law: bounded, gains: [2.5, 0.5, 0.5]}
task:
  barrier:
    polygon: [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]
"""


def _write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _team(count: int = 5, seed: int | None = None, box_seed: int | None = None) -> str:
    head = "duration: 10\n" + (f"seed: {seed}\n" if seed is not None else "")
    extra = f", seed: {box_seed}" if box_seed is not None else ""
    return head + TEAM.format(count=count, box_seed=extra)


def test_every_key_reaches_the_domain(tmp_path: Path) -> None:
    text = """\
name: crop
frame: local
origin: {lat: 47.397742, lon: 8.545594, alt: 488}
seed: 3
duration: 200
vehicles:
  count: 3
  initial_positions: [[0, 0, 0], [2, 0, 0], [4, 0, 0]]
  max_speed: 3.5
  sensing_range: 1.5
  comm_range: 10
  footprint_width: 3.0
control:
  law: repulsive
  gains: [2.5, 0.5, 0.5]
  gamma: 1.5
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 50
  setpoint: attitude
  tracking: {l1: [2, 2.5, 3], l2: [2.5, 3, 4], lij: [1, 1, 1], mu1: 2, mu2: 1.5}
task:
  path:
    polygon: [[0, 0, 2], [8, 0, 2], [8, 2, 2], [0, 2, 2]]
    waypoints: [[0, 0, 2], [0, 38, 2], [8, 38, 2], [8, 0, 2]]
    speed: 1.0
    max_accel: 0.5
    field: [[0, 0, 0], [32, 0, 0], [32, 40, 0], [0, 40, 0]]
end_action: rtl
failures:
  - {vehicle: 3, kill_at: 21.5}
connections: [udpin://0.0.0.0:14540, 'serial:///dev/ttyUSB0:57600', tcpout://10.0.0.5:5760]
"""
    mission = load_mission(_write(tmp_path, text))
    assert mission.name == "crop"
    assert mission.origin is not None
    assert (mission.origin.lat_deg, mission.origin.lon_deg, mission.origin.alt_m) == (
        47.397742, 8.545594, 488.0,
    )
    assert mission.seed == 3 and mission.duration_s == 200.0
    np.testing.assert_array_equal(mission.vehicles.initial_positions_m[2], [4, 0, 0])
    assert mission.vehicles.footprint_width_m == 3.0
    assert mission.vehicles.comm_range_m == 10.0
    control = mission.control
    assert control.law == "repulsive" and control.gamma == 1.5
    assert control.repulsion_gain_diag == (1.0, 1.0, 1.0)
    assert control.repulsion_distance_m == 0.5
    assert control.rate_hz == 50.0 and control.setpoint == "attitude"
    assert control.tracking == TrackingGains((2, 2.5, 3), (2.5, 3, 4), (1, 1, 1), 2, 1.5)
    task = mission.task
    assert isinstance(task, PathTask)
    assert task.waypoints_m.shape == (4, 3) and task.max_accel_m_s2 == 0.5
    assert task.field_m is not None and task.field_m.shape == (4, 3)
    assert mission.end_action == "rtl"
    # system id 3 (1-based, as in the file) is vehicle index 2
    assert [(f.vehicle_index, f.at_s, f.kind) for f in mission.failures] == [(2, 21.5, "kill")]
    assert mission.connections == (
        "udpin://0.0.0.0:14540", "serial:///dev/ttyUSB0:57600", "tcpout://10.0.0.5:5760",
    )
    assert mission.source == str(tmp_path / "m.yaml")


def test_defaults(tmp_path: Path) -> None:
    mission = load_mission(_write(tmp_path, _team() + BARRIER, name="my-barrier.yaml"))
    assert mission.name == "my-barrier"  # the file's stem
    assert mission.frame == "local" and mission.origin is None
    assert mission.seed == 0 and mission.end_action == "land"
    assert mission.failures == () and mission.connections == ()
    control = mission.control
    assert control.gamma == 1.0 and control.rate_hz == 20.0 and control.setpoint == "velocity"
    assert control.repulsion_gain_diag == (0.0, 0.0, 0.0)
    assert control.tracking == TrackingGains()
    assert mission.vehicles.footprint_width_m is None


def test_random_box_is_seeded_deterministic_and_inside(tmp_path: Path) -> None:
    a = load_mission(_write(tmp_path, _team(count=50, seed=11) + BARRIER, "a.yaml"))
    b = load_mission(_write(tmp_path, _team(count=50, seed=11) + BARRIER, "b.yaml"))
    c = load_mission(_write(tmp_path, _team(count=50, seed=12) + BARRIER, "c.yaml"))
    pa = a.vehicles.initial_positions_m
    np.testing.assert_array_equal(pa, b.vehicles.initial_positions_m)
    assert not np.allclose(pa, c.vehicles.initial_positions_m)
    assert pa.shape == (50, 3)
    assert np.all(pa >= [0, 0, 0]) and np.all(pa <= [4, 4, 2])
    # The positions span the box rather than sitting in a corner.
    assert np.all(pa.max(axis=0) - pa.min(axis=0) > [3, 3, 1.5])
    # The documented generator: numpy default_rng(seed).uniform(min, max, (count, 3)).
    expected = np.random.default_rng(11).uniform([0, 0, 0], [4, 4, 2], size=(50, 3))
    np.testing.assert_array_equal(pa, expected)


def test_random_box_own_seed_overrides_mission_seed(tmp_path: Path) -> None:
    own = load_mission(_write(tmp_path, _team(seed=1, box_seed=9) + BARRIER, "own.yaml"))
    top = load_mission(_write(tmp_path, _team(seed=9) + BARRIER, "top.yaml"))
    np.testing.assert_array_equal(
        own.vehicles.initial_positions_m, top.vehicles.initial_positions_m
    )


def test_random_box_flat_axis_is_allowed() -> None:
    pos = random_box_positions(10, [0, 0, 2], [4, 4, 2], seed=0)
    assert np.all(pos[:, 2] == 2.0)


def test_extruded_piece_and_backwards_sweep(tmp_path: Path) -> None:
    text = _team() + """\
control: {law: linear, gains: [0.3, 0.3, 0.3]}
task:
  sweep:
    volume:
      - extrude:
          outline: [[0, 0], [10, 0], [10, 10], [7.5, 10], [7.5, 5], [2.5, 5], [2.5, 10], [0, 10]]
          from: 10
          to: 60
    axis: x
    speed: 1.5
    start: 60
    end: 10
"""
    task = load_mission(_write(tmp_path, text)).task
    assert isinstance(task, SweepTask)
    (piece,) = task.volume
    assert isinstance(piece, ExtrudedPolygon)
    assert piece.outline_m.shape == (8, 2)
    assert (piece.start_m, piece.end_m) == (10.0, 60.0)
    assert task.direction == -1.0


def test_extruded_outline_is_checked_in_its_plane(tmp_path: Path) -> None:
    text = _team() + """\
control: {law: linear, gains: [0.3, 0.3, 0.3]}
task:
  sweep:
    volume:
      - extrude: {outline: [[0, 0], [10, 10], [10, 0], [0, 6]], from: 0, to: 5}
    axis: z
    speed: 1.0
    start: 0
    end: 5
"""
    path = _write(tmp_path, text)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert str(info.value).startswith(
        f"{path}:13: task.sweep.volume[0].extrude.outline: invalid polygon: region outline is "
        "self-intersecting"
    )


def test_scientific_notation_is_a_number(tmp_path: Path) -> None:
    text = _team().replace("max_speed: 3.5", "max_speed: 35e-1") + BARRIER
    assert load_mission(_write(tmp_path, text)).vehicles.max_speed_m_s == 3.5


def test_line_map_records_keys_and_items() -> None:
    data, lines = parse_yaml_with_lines("a: 1\nb:\n  - [1, 2]\n  - c: 3\n    d: 4\n", "f.yaml")
    assert data == {"a": 1, "b": [[1, 2], {"c": 3, "d": 4}]}
    assert lines.line_of(("a",)) == 1
    assert lines.line_of(("b",)) == 2
    assert lines.line_of(("b", 0, 1)) == 3
    assert lines.line_of(("b", 1, "d")) == 5
    assert lines.line_of(("b", 1, "missing")) == 4  # nearest existing ancestor


def test_recursive_alias_is_an_error_not_a_hang(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: &a [*a]\n")
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert str(info.value) == f"{path}:1: name[0]: recursive YAML alias"
