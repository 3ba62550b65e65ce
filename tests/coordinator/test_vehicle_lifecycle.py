"""One vehicle's lifecycle, sans-IO: a `VehicleLifecycle` stepped on an explicit clock against
the fake PX4 (real bytes both ways), without a policy or a session."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fake_px4 import FakePx4, FleetLink, spawn_origin

from gcs_swarm.coordinator.lifecycle import VehicleLifecycle, VehicleState
from gcs_swarm.coordinator.phases import PhaseConfig
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.autopilots.base import FlightMode
from gcs_swarm.vehicles.fleet import Fleet

ORIGIN = Origin(47.397742, 8.545594, 488.0)
CFG = PhaseConfig()
DT = 0.05
TAKEOFF_Z_M = 3.0
S = VehicleState


class Bench:
    """One fake PX4, the fleet and one lifecycle on a shared clock ``t``."""

    def __init__(self, *, read_hover_thrust: bool = False, **fake: object) -> None:
        self.fleet = Fleet(245, 190, ORIGIN)
        self.fake = FakePx4(1, spawn_origin(ORIGIN, [1.0, -2.0, 0.0]), **fake)  # type: ignore[arg-type]
        self.link = FleetLink(self.fleet, [self.fake], DT)
        self.events: list[tuple[float, str, str]] = []
        self.lc = VehicleLifecycle(1, self.fleet, CFG,
                                   lambda t, level, text: self.events.append((t, level, text)),
                                   read_hover_thrust=read_hover_thrust)
        self.t = 0.0
        self.states = [self.lc.state]
        self.stream = False
        self.run(lambda t: 1 not in self.fleet.vehicles
                 or self.fleet.vehicles[1].pos_enu_m is None, 2.0)

    def run(self, step: Callable[[float], object], timeout_s: float) -> float:
        """Step until ``step(t)`` returns falsy (a lifecycle step: "still in progress");
        returns that time."""
        end = self.t + timeout_s
        while self.t <= end:
            self.fleet.poll(self.t)
            self.link.telemetry(self.t)
            if self.stream:
                self.link.hold_setpoints(self.t, [1])
            busy = step(self.t)
            self.link.deliver(self.t)
            if self.states[-1] is not self.lc.state:
                self.states.append(self.lc.state)
            if not busy:
                return self.t
            self.t = round(self.t + DT, 6)
        raise AssertionError(f"timed out in {self.lc.state}: {self.texts}")

    def wait(self, duration_s: float) -> None:
        until = self.t + duration_s
        self.run(lambda t: t < until, duration_s + DT)

    @property
    def texts(self) -> list[str]:
        return [text for _, _, text in self.events]

    def sent(self) -> list[str]:
        """What reached the fake: message types, commands as CMD<id>:<param1|param2>."""
        out = []
        for m in self.fake.received:
            if m.get_type() == "COMMAND_LONG":
                p = m.param2 if m.command == 176 else m.param1
                out.append(f"CMD{m.command}:{p:g}")
            elif m.get_type() == "PARAM_SET":
                out.append(f"PARAM_SET {m.param_id}")
            elif m.get_type() == "PARAM_REQUEST_READ":
                out.append(f"PARAM_READ {m.param_id}")
            else:
                out.append(m.get_type())
        return out

    def to_member(self) -> None:
        """CONNECT -> MEMBER, as the policy drives it for one vehicle."""
        lc = self.lc
        lc.start_preflight(self.t)
        self.run(lambda t: not lc.params_done, 5.0)
        assert lc.finish_preflight(self.t), self.texts
        lc.arm(self.t)
        self.run(lc.step_arm, CFG.arm_timeout_s)
        lc.plan_takeoff(self.t, TAKEOFF_Z_M, self.t)
        self.run(lambda t: lc.step_takeoff(t, ORIGIN), CFG.takeoff_timeout_s)
        lc.start_stream(self.t)
        self.stream = True
        self.wait(CFG.stream_lead_s)  # setpoints first (PX4 rejects OFFBOARD without them)
        self.run(lc.step_offboard, CFG.offboard_timeout_s)
        assert lc.state is S.MEMBER, self.texts


def test_one_vehicle_walks_every_state_from_connect_to_landed() -> None:
    b = Bench()
    lc = b.lc
    b.to_member()
    # preflight: COM_OBL_RC_ACT set to Hold (5), COM_OF_LOSS_T read, both reported
    assert lc.params["COM_OBL_RC_ACT"].value == 5 and lc.params["COM_OF_LOSS_T"].value == 1.0
    assert "vehicle 1 (PX4): COM_OF_LOSS_T=1, COM_OBL_RC_ACT=5" in b.texts
    # take-off: NAV_TAKEOFF to the mission height as AMSL (param7), climbed to within the
    # lifecycle's tolerance
    takeoff = next(m for m in b.fake.received if m.get_type() == "COMMAND_LONG"
                   and m.command == 22)
    assert takeoff.param7 == pytest.approx(ORIGIN.alt_m + TAKEOFF_Z_M, abs=1e-3)
    assert lc.at_altitude
    assert lc.vehicle.pos_enu_m[2] >= TAKEOFF_Z_M - CFG.takeoff_tolerance_m
    assert lc.was_member and lc.active and lc.streams
    b.stream = False
    assert lc.step_end(b.t, "land") and lc.state is S.RETURNED
    b.run(lambda t: lc.step_end(t, "land"), 30.0)
    assert lc.state is S.LANDED and not b.fake.armed and b.fake.pos_ned[2] == 0.0
    assert b.states == [S.CONNECT, S.PREFLIGHT, S.ARM, S.TAKEOFF, S.STREAM, S.OFFBOARD,
                        S.MEMBER, S.RETURNED, S.LANDED]
    kinds = [k for k in b.sent() if k != "SET_POSITION_TARGET_LOCAL_NED"]
    assert kinds == ["PARAM_READ COM_OF_LOSS_T", "PARAM_SET COM_OBL_RC_ACT", "CMD400:1",
                     "CMD22:nan", "CMD176:6", "CMD21:nan"]
    # PX4's order: setpoints streamed before the OFFBOARD switch
    sent = b.sent()
    assert "SET_POSITION_TARGET_LOCAL_NED" in sent[:sent.index("CMD176:6")]


def test_a_refused_arm_drops_the_vehicle_and_nothing_more_is_sent() -> None:
    b = Bench(refuse_arm=True)
    lc = b.lc
    lc.start_preflight(b.t)
    b.run(lambda t: not lc.params_done, 5.0)
    assert lc.finish_preflight(b.t)
    lc.arm(b.t)
    b.run(lc.step_arm, CFG.arm_timeout_s)
    assert lc.state is S.DROPPED and lc.dropped == "refused to arm (temporarily_rejected)"
    assert "vehicle 1 dropped: refused to arm (temporarily_rejected)" in b.texts
    assert not lc.streams  # on the ground: no setpoints
    assert not lc.step_end(b.t, "land") and lc.state is S.LANDED  # never armed: nothing to do
    assert [k for k in b.sent() if k.startswith("CMD")] == ["CMD400:1"]


def test_a_member_whose_link_drops_is_dropped_after_the_link_timeout_and_back_after() -> None:
    b = Bench(of_loss_t_s=100.0)  # the fake keeps OFFBOARD through the outage
    lc = b.lc
    b.to_member()
    killed = b.t
    b.fake.alive = False
    b.run(lambda t: lc.watch_health(t) is None, 5.0)
    # 3 s after the last 1 Hz heartbeat, which came up to 1 s before the kill
    assert 2.0 <= b.t - killed <= CFG.link_timeout_s + DT
    assert lc.state is S.DROPPED and lc.dropped == "heartbeat lost"
    assert lc.streams  # still armed in the air: it keeps getting setpoints
    b.fake.alive = True
    back = b.t
    b.run(lambda t: (lc.watch_health(t), not lc.active)[1], 2.0)
    assert lc.state is S.MEMBER and b.t - back <= 1.0 + DT  # the next heartbeat
    assert "vehicle 1 is back: re-integrated" in b.texts


def test_a_vehicle_that_held_through_a_link_loss_is_switched_back_to_offboard() -> None:
    b = Bench(of_loss_t_s=100.0)
    lc = b.lc
    b.to_member()
    b.fake.alive = False
    b.run(lambda t: lc.watch_health(t) is None, 5.0)
    b.fake.mode = FlightMode.HOLD  # what COM_OBL_RC_ACT = 5 makes PX4 do without setpoints
    b.fake.alive = True
    before = len(b.fake.received)
    b.run(lambda t: (lc.watch_health(t), not lc.active)[1], 3.0)
    assert lc.state is S.MEMBER
    later = [m for m in b.fake.received[before:] if m.get_type() == "COMMAND_LONG"]
    assert [(m.command, m.param2) for m in later] == [(176, 6.0)]  # DO_SET_MODE OFFBOARD


def test_a_pilot_take_over_drops_the_vehicle_and_it_is_not_taken_back() -> None:
    b = Bench()
    lc = b.lc
    b.to_member()
    b.fake.mode = FlightMode.POSCTL
    b.run(lambda t: lc.watch_health(t) is None, 2.0)
    assert lc.dropped == "pilot took over" and not lc.streams
    before, until = len(b.fake.received), b.t + 5.0
    b.run(lambda t: (lc.watch_health(t), t < until)[1], 6.0)
    assert not [m for m in b.fake.received[before:] if m.get_type() == "COMMAND_LONG"]


def test_a_member_that_leaves_offboard_is_dropped_and_re_integrated_when_it_returns() -> None:
    b = Bench()
    lc = b.lc
    b.to_member()
    b.fake.mode = FlightMode.HOLD
    b.run(lambda t: lc.watch_health(t) is None, 2.0)
    assert lc.dropped == "left offboard (hold)" and lc.streams
    b.fake.mode = FlightMode.OFFBOARD
    b.run(lambda t: (lc.watch_health(t), not lc.active)[1], 2.0)
    assert lc.state is S.MEMBER


def test_an_autopilot_without_a_strategy_is_refused_at_preflight_and_never_commanded() -> None:
    b = Bench(autopilot_id=3)  # ArduPilot
    lc = b.lc
    lc.start_preflight(b.t)
    assert lc.params_done  # nothing to read for an unknown autopilot
    assert not lc.finish_preflight(b.t)
    assert lc.dropped == ("preflight: autopilot MAV_AUTOPILOT_ARDUPILOTMEGA (no strategy; "
                          "supported: PX4)")
    b.fake.armed = True  # armed by someone else: still not ours to command
    b.wait(1.0)
    assert not lc.step_end(b.t, "land")
    assert not [k for k in b.sent() if k.startswith(("CMD", "PARAM"))]


def test_hover_thrust_is_read_without_holding_preflight_and_fixed_when_streaming_starts() -> None:
    b = Bench(read_hover_thrust=True, params={"MPC_THR_HOVER": 0.45})
    b.to_member()
    assert b.lc.hover_thrust_norm == pytest.approx(0.45, abs=1e-7)  # float32 on the wire
    assert "vehicle 1: hover thrust 0.450 (MPC_THR_HOVER)" in b.texts
    assert "PARAM_READ MPC_THR_HOVER" in b.sent()


def test_unknown_hover_thrust_leaves_the_default_and_says_so() -> None:
    b = Bench(read_hover_thrust=True)  # the fake, like the built-in simulator, has none
    lc = b.lc
    lc.start_preflight(b.t)
    b.run(lambda t: not lc.params_done, 1.0)
    assert lc.hover_read is not None and not lc.hover_read.done  # preflight did not wait
    b.to_member()
    assert lc.hover_thrust_norm is None
    assert ("info", "vehicle 1: MPC_THR_HOVER no answer: thrust normalised with the default "
            "hover thrust") in [(lvl, s) for _, lvl, s in b.events]


def test_hover_thrust_out_of_the_autopilots_range_is_ignored() -> None:
    b = Bench(read_hover_thrust=True, params={"MPC_THR_HOVER": 0.95})  # PX4 allows 0.1..0.8
    b.to_member()
    assert b.lc.hover_thrust_norm is None
    assert any(lvl == "warning" and "MPC_THR_HOVER 0.95 out of range" in s
               for _, lvl, s in b.events)


def test_dropped_vehicle_landed_on_take_off_timeout() -> None:
    b = Bench()
    lc = b.lc
    lc.start_preflight(b.t)
    b.run(lambda t: not lc.params_done, 5.0)
    lc.finish_preflight(b.t)
    lc.arm(b.t)
    b.run(lc.step_arm, CFG.arm_timeout_s)
    lc.plan_takeoff(b.t, 50.0, b.t)  # beyond what the fake climbs to in 2 s
    until = b.t + 2.0
    b.run(lambda t: lc.step_takeoff(t, ORIGIN) and t < until, 3.0)
    lc.takeoff_timed_out(b.t)
    assert lc.dropped == "did not reach take-off altitude in time"
    b.wait(DT)
    assert b.sent()[-1] == "CMD21:nan" and b.fake.mode is FlightMode.LAND
