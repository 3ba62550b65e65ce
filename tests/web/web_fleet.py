"""Helpers (no tests) of the live page's tests: a small mission flown by in-memory fake PX4s on
virtual time (tests/coordinator/fake_px4.py): a 12 x 12 m F(t) moving 30 m east over a
42 x 12 m field, with a 4 m square footprint."""

from __future__ import annotations

from fake_px4 import FakePx4, spawn_origin

from gcs_swarm.coordinator.phases import PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mission.domain import (
    ControlConfig,
    Mission,
    Origin,
    PathTask,
    VehicleTeam,
    frozen_array,
)

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FIELD_M = [[0, 0, 0], [42, 0, 0], [42, 12, 0], [0, 12, 0]]
FOOTPRINT_M = 4.0
DURATION_S = 30.0


def moving_mission(n: int = 3, frame: str = "local") -> Mission:
    start = [[1.0 + 3.0 * i, -2.0, 0.0] for i in range(n)]
    task = PathTask(frozen_array([[0, 0, 2], [12, 0, 2], [12, 12, 2], [0, 12, 2]]),
                    frozen_array([[0, 0, 2], [30, 0, 2]]), speed_m_s=1.0,
                    field_m=frozen_array(FIELD_M))
    return Mission(
        name="web-fake", source="web-fake.yaml", frame=frame,  # type: ignore[arg-type]
        vehicles=VehicleTeam(n, frozen_array(start), 3.0, 5.0, 50.0,
                             footprint_width_m=FOOTPRINT_M),
        control=ControlConfig(law="repulsive", gain_diag=(1.5, 1.5, 1.5),
                              repulsion_gain_diag=(1.0, 1.0, 1.0), repulsion_distance_m=0.5),
        task=task, duration_s=DURATION_S, origin=ORIGIN, end_action="land")


def moving_fleet(n: int = 3, frame: str = "local"
                 ) -> tuple[CoordinatorSession, list[FakePx4]]:
    mission = moving_mission(n, frame)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p))
                for i, p in enumerate(mission.vehicles.initial_positions_m)]
    return CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0)), vehicles
