"""Small stand-ins for the flight dynamics, controller and autopilot (world tests only)."""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs_swarm.mavlink import Packer, mavlink2
from sim_bridge.autopilot.failures import Failure, FailureKind
from sim_bridge.clock import SimClock
from sim_bridge.flight.types import ControlTarget, FleetState, FloatArray
from sim_bridge.link_model import LinkPlan
from sim_bridge.world import SimConfig, World

_MAV = mavlink2.MAVLink(None)


class FakeFdm:
    """Point masses: climb at 1 m/s while motors are on, fall at g when disabled."""

    def __init__(self, spawn_enu_m: FloatArray) -> None:
        self.state = FleetState.at_rest(spawn_enu_m)
        self.enabled = np.ones(len(spawn_enu_m), dtype=bool)

    def step(self, rotor_thrust_cmd_n: FloatArray, dt_s: float) -> None:
        vz = self.state.vel_enu_m_s[:, 2]
        vz[:] = np.where(
            self.enabled, np.where(rotor_thrust_cmd_n.sum(axis=1) > 0, 1.0, 0.0), vz - 9.81 * dt_s
        )
        self.state.pos_enu_m[:, 2] += vz * dt_s

    def set_motors_enabled(self, mask: Any) -> None:
        self.enabled = np.asarray(mask, dtype=bool).copy()


class FakeController:
    def compute(self, state: FleetState, target: ControlTarget, dt_s: float) -> FloatArray:
        return np.where(target.motors_on[:, None], 1.0, 0.0) * np.ones((len(target.motors_on), 4))


class FakeAutopilot:
    """Heartbeat at 1 Hz of sim time; ACKs COMMAND_LONG; arm (400, p1=1) turns motors on."""

    def __init__(self, sys_id: int) -> None:
        self.sys_id = sys_id
        self.armed = False
        self.link_silent = False
        self.link_loss_fraction = 0.0
        self.link_delay_s = 0.0
        self.injected: list[tuple[Failure, float]] = []
        self.received: list[tuple[str, float]] = []
        self._next_hb_s = 0.0

    def handle_message(self, msg: Any, now_s: float) -> list[Any]:
        self.received.append((msg.get_type(), now_s))
        if msg.get_type() == "COMMAND_LONG":
            if msg.command == 400:
                self.armed = msg.param1 == 1
            return [_MAV.command_ack_encode(msg.command, 0, 0, 0, msg.get_srcSystem(), 0)]
        return []

    def update(self, now_s: float, state: FleetState, i: int) -> list[Any]:
        if now_s + 1e-9 >= self._next_hb_s:
            self._next_hb_s += 1.0
            return [_MAV.heartbeat_encode(2, 12, 129 if self.armed else 1, 0, 4, 3)]
        return []

    def write_target(self, target: ControlTarget, i: int) -> None:
        target.motors_on[i] = self.armed

    def inject(self, failure: Failure, now_s: float) -> None:
        self.injected.append((failure, now_s))
        kind = failure.kind
        if kind in (FailureKind.KILL, FailureKind.LINK_CUT):
            self.link_silent = True
        elif kind == FailureKind.LINK_LOSS:
            self.link_loss_fraction = failure.value
        elif kind == FailureKind.LINK_DELAY:
            self.link_delay_s = failure.value


def fake_world(config: SimConfig, send: Any, clock: SimClock) -> World:
    """A world of fakes with the real World, packers and link model."""
    return World(
        fdm=FakeFdm(config.spawn_array()),
        controller=FakeController(),
        autopilots=[FakeAutopilot(i + 1) for i in range(config.count)],
        packers=[Packer(i + 1, 1, signing_key=config.signing_key) for i in range(config.count)],
        send=send,
        clock=clock,
        link_rng=np.random.default_rng(config.seed),
        failures=config.failures,
        physics_rate_hz=config.physics_rate_hz,
        autopilot_every=config.autopilot_every,
        links=LinkPlan(config.links, seed=config.seed),
    )
