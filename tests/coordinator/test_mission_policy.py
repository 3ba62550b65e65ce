"""The mission policy, sans-IO: `MissionPolicy` over a fleet of fake PX4s on an explicit clock
(real bytes both ways); the test does the session's part (hold setpoints to ``stream_ids``,
the control tick's mean |C - p| on JOIN)."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fake_px4 import FakePx4, FleetLink, spawn_origin

from gcs_swarm.coordinator.lifecycle import VehicleState
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.policy import MissionPolicy
from gcs_swarm.mission.domain import (
    BarrierTask,
    ControlConfig,
    Mission,
    Origin,
    VehicleTeam,
    frozen_array,
)
from gcs_swarm.vehicles.fleet import Fleet

ORIGIN = Origin(47.397742, 8.545594, 488.0)
WALL = frozen_array([[0, 0, 2], [12, 0, 2], [12, 12, 2], [0, 12, 2]])  # horizontal, z = 2
DT = 0.05


def _mission(n: int, origin: Origin | None = ORIGIN) -> Mission:
    start = [[1.0 + 3.0 * i, -2.0, 0.0] for i in range(n)]
    return Mission(
        name="policy", source="policy.yaml", frame="local",
        vehicles=VehicleTeam(n, frozen_array(start), 3.0, 5.0, 50.0),
        control=ControlConfig(law="repulsive", gain_diag=(1.5, 1.5, 1.5),
                              repulsion_gain_diag=(1.0, 1.0, 1.0), repulsion_distance_m=0.5),
        task=BarrierTask(WALL), duration_s=5.0, origin=origin,
    )


class Run:
    """A policy, its fleet and fake PX4s spawned at ``spawn_enu_m`` (mission frame)."""

    def __init__(self, n: int, spawn_enu_m: list[list[float]], config: PhaseConfig,
                 *, mission_origin: Origin | None = ORIGIN, **fake: object) -> None:
        """``mission_origin`` None: a local mission without ``origin:`` (the fakes still
        spawn about ORIGIN)."""
        self.fleet = Fleet(245, 190, mission_origin)
        self.fakes = [FakePx4(i + 1, spawn_origin(ORIGIN, p), **fake)  # type: ignore[arg-type]
                      for i, p in enumerate(spawn_enu_m)]
        self.link = FleetLink(self.fleet, self.fakes, DT)
        self.policy = MissionPolicy(_mission(n, mission_origin), self.fleet, config)
        self.t = 0.0
        self.seen: list[tuple[Phase, list[int], list[int]]] = []

    def until(self, done: Callable[[], bool], timeout_s: float) -> float:
        end = self.t + timeout_s
        p = self.policy
        while self.t <= end:
            self.link.telemetry(self.t)
            p.step(self.t)
            stream = p.stream_ids()
            self.link.hold_setpoints(self.t, stream)
            if p.phase is Phase.JOIN:
                p.note_cvt_error(0.0)  # the control tick: every vehicle on its centroid
            self.seen.append((p.phase, stream, p.partition_ids()))
            self.link.deliver(self.t)
            if done():
                return self.t
            self.t = round(self.t + DT, 6)
        raise AssertionError(f"timed out in {p.phase}: {self.texts}")

    def phase_is(self, phase: Phase) -> Callable[[], bool]:
        return lambda: self.policy.phase is phase

    @property
    def texts(self) -> list[str]:
        return [e.text for e in self.policy.events]

    def commands_sent(self) -> int:
        return sum(m.get_type() in ("COMMAND_LONG", "PARAM_SET", "PARAM_REQUEST_READ")
                   for f in self.fakes for m in f.received)


def test_a_quorum_starts_the_mission_with_the_vehicles_heard_at_the_connect_timeout() -> None:
    run = Run(3, [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0,
                                                                    quorum=2))
    t = run.until(run.phase_is(Phase.PREFLIGHT), 10.0)
    assert t == pytest.approx(5.0, abs=DT)  # not before the timeout: vehicle 3 may come
    assert sorted(run.policy.plans) == [1, 2]
    connected = next(e for e in run.policy.events if e.text.startswith("connected"))
    assert connected.text == "connected: vehicles [1, 2] (1 missing)"
    assert connected.level == "warning"


def _same(a: Origin | None, b: Origin) -> bool:
    """Equal to HOME_POSITION's resolution: 1e-7 deg (degE7), 1 mm."""
    return a is not None and (a.lat_deg, a.lon_deg) == pytest.approx(
        (b.lat_deg, b.lon_deg), abs=1e-7) and abs(a.alt_m - b.alt_m) <= 1e-3


def test_a_mission_without_origin_is_placed_at_the_lowest_system_ids_home() -> None:
    """Homes arrive in any order (here vehicle 1 is heard last): the origin waits for the
    mission's vehicle count, then takes vehicle 1's home, whatever came first."""
    spawn = [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0], [7.0, -2.0, 0.0]]
    run = Run(3, spawn, PhaseConfig(connect_timeout_s=30.0), mission_origin=None)
    run.fakes[0].alive = False
    run.until(lambda: run.t >= 3.0, 5.0)
    assert run.fleet.mission_origin is None and run.policy.phase is Phase.CONNECT
    run.fakes[0].alive = True
    run.until(run.phase_is(Phase.PREFLIGHT), 10.0)
    assert _same(run.fleet.mission_origin, run.fakes[0].origin)
    assert run.policy.origin_source == "vehicle 1's home"
    said = next(t for t in run.texts if t.startswith("mission origin"))
    assert said.startswith("mission origin: the home of vehicle 1, the lowest system id of "
                           "[1, 2, 3]")
    # the mission frame is vehicle 1's home: vehicle 2 sits where it spawned relative to it
    v2 = run.fleet.vehicles[2].pos_enu_m
    # (homes and origins travel as degE7: 1e-7 deg of longitude is 7.5 mm here, each way)
    assert v2 is not None and v2[:2] == pytest.approx([3.0, 0.0], abs=0.015)


def test_at_the_connect_timeout_the_origin_is_the_lowest_home_heard() -> None:
    spawn = [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0], [7.0, -2.0, 0.0]]
    run = Run(3, spawn, PhaseConfig(connect_timeout_s=5.0, quorum=2), mission_origin=None)
    run.fakes[0].alive = False  # vehicle 1 never comes
    t = run.until(run.phase_is(Phase.PREFLIGHT), 10.0)
    assert t == pytest.approx(5.0, abs=DT)
    assert _same(run.fleet.mission_origin, run.fakes[1].origin)
    assert sorted(run.policy.plans) == [2, 3]


def test_without_a_quorum_the_connect_timeout_aborts_before_anything_is_sent() -> None:
    run = Run(3, [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0))
    run.until(lambda: run.policy.finished, 10.0)
    p = run.policy
    assert p.phase is Phase.ABORTED and p.exit_code == 1 and not p.completed
    assert ("only 2 of 3 vehicles ready within 5 s (quorum 3): heard [1, 2]"
            in [e.text for e in p.events if e.level == "error"])
    assert run.commands_sent() == 0


@pytest.mark.parametrize("stagger", ["vertical", "temporal"])
def test_vehicles_that_start_close_together_take_off_on_different_levels(stagger) -> None:
    # vehicles 1 and 2 start 1 m apart (< stagger_radius_m 3 m), vehicle 3 10 m away
    spawn = [[1.0, -2.0, 0.0], [2.0, -2.0, 0.0], [11.0, -2.0, 0.0]]
    cfg = PhaseConfig(connect_timeout_s=5.0, stagger=stagger)
    run = Run(3, spawn, cfg)
    run.until(run.phase_is(Phase.OFFBOARD), 60.0)
    plans = run.policy.plans
    base_z = 2.0  # F(0) is at z = 2 (>= min_takeoff_alt_m)
    if stagger == "vertical":
        assert [plans[i].takeoff_z_m for i in (1, 2, 3)] == [base_z, base_z + cfg.stagger_dz_m,
                                                            base_z]
    else:
        assert [plans[i].takeoff_z_m for i in (1, 2, 3)] == [base_z] * 3
        sent = [plans[i].takeoff_cmd.sent_s for i in (1, 2, 3)]  # type: ignore[union-attr]
        assert sent[1] - sent[0] == pytest.approx(cfg.stagger_dt_s, abs=DT)  # one tick
        assert sent[2] == sent[0]
    assert all(plans[i].at_altitude for i in (1, 2, 3))


def test_stream_and_partition_follow_the_phases_and_the_run_completes() -> None:
    run = Run(2, [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0))
    run.until(lambda: run.policy.finished, 200.0)
    p = run.policy
    assert p.phase is Phase.DONE and p.exit_code == 0 and p.completed, run.texts
    for phase, stream, part in run.seen:
        if phase in (Phase.CONNECT, Phase.PREFLIGHT, Phase.ARM, Phase.TAKEOFF):
            assert stream == [] and part == []
        elif phase is Phase.OFFBOARD:
            assert stream == [1, 2] and part == []  # setpoints before the mode switch
        elif phase in (Phase.JOIN, Phase.RUN):
            assert stream == [1, 2] and part == [1, 2]
        else:
            assert part == []
    end = [stream for phase, stream, _ in run.seen if phase is Phase.END]
    assert end[0] == [1, 2] and end[-1] == []  # until each land is acknowledged
    run_ticks = [t for t, (phase, _, _) in enumerate(run.seen) if phase is Phase.RUN]
    assert len(run_ticks) * DT == pytest.approx(_mission(2).duration_s, abs=DT)
    assert all(pl.state is VehicleState.LANDED for pl in p.plans.values())
    assert all(not f.armed and f.pos_ned[2] == 0.0 for f in run.fakes)


def test_an_operator_stop_in_run_lands_every_vehicle_and_exits_1() -> None:
    run = Run(2, [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0))
    run.until(lambda: run.policy.task_time_s(run.t) >= 2.0, 200.0)
    p = run.policy
    p.stop(run.t, "operator stop")
    p.stop(run.t, "operator stop")  # a second stop changes nothing
    assert p.phase is Phase.END and p.exit_code == 1
    run.until(lambda: p.finished, 60.0)
    assert p.phase is Phase.ABORTED and p.exit_code == 1 and not p.completed
    assert run.texts.count("stopping: operator stop") == 1
    assert all(not f.armed and f.pos_ned[2] == 0.0 for f in run.fakes)


def test_every_vehicle_lost_in_run_aborts_and_counts_them_lost() -> None:
    run = Run(2, [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0))
    run.until(run.phase_is(Phase.RUN), 200.0)
    for f in run.fakes:
        f.alive = False
    run.until(lambda: run.policy.finished, 10.0)
    p = run.policy
    assert p.phase is Phase.ABORTED and p.exit_code == 1
    assert sorted(p.lost_ids) == [1, 2] and "every vehicle lost" in run.texts


def test_a_system_id_shared_by_two_vehicles_aborts_as_bad_input() -> None:
    run = Run(1, [[1.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0))
    run.until(lambda: 1 in run.fleet.vehicles, 2.0)
    run.fleet.duplicates.add(1)  # what the core's path table reports
    run.until(lambda: run.policy.finished, 1.0)
    p = run.policy
    assert p.phase is Phase.ABORTED and p.exit_code == 2  # EXIT_BAD_INPUT
    assert "duplicate system id 1: heard from two links/addresses" in run.texts
    assert run.commands_sent() == 0


def test_a_failure_ends_at_once_without_an_end_action() -> None:
    run = Run(2, [[1.0, -2.0, 0.0], [4.0, -2.0, 0.0]], PhaseConfig(connect_timeout_s=5.0))
    run.until(run.phase_is(Phase.RUN), 200.0)
    before = run.commands_sent()
    run.policy.fail(run.t, "the simulator is gone")
    p = run.policy
    assert p.phase is Phase.ABORTED and p.exit_code == 1
    run.until(lambda: True, 1.0)
    assert run.commands_sent() == before  # nothing was commanded
