"""Sans-IO harness for the autopilot core: explicit ``now``, a kinematic stand-in, real codecs.

Every message sent to the vehicle is packed by a GCS-side pymavlink encoder and decoded back
(so ``get_srcSystem()`` is real); every message the vehicle produces is packed by a
vehicle-side encoder, so a wrong field type or range fails the test that produced it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.core import Autopilot, VehicleIdentity
from sim_bridge.autopilot.estimator import NO_NOISE, NoiseSpec
from sim_bridge.flight.types import ControlTarget, FleetState

ORIGIN = (47.397742, 8.545594, 488.0)
GCS_SYS, GCS_COMP = 245, 190
HOVER_THRUST_N = 1.5 * 9.81 / 4
NAN = math.nan


class Harness:
    """One autopilot, one FleetState row driven by a first-order kinematic model at 100 Hz."""

    def __init__(
        self,
        params: dict[str, float] | None = None,
        spawn_enu_m: tuple[float, float, float] = (10.0, 20.0, 0.0),
        instance: int = 0,
        dt_s: float = 0.01,
        seed: int = 0,
        ekf_warmup_s: float = 3.0,
        noise: NoiseSpec | None = None,
    ) -> None:
        self.identity = VehicleIdentity(
            instance, instance + 1, np.array(spawn_enu_m), ORIGIN[0], ORIGIN[1], ORIGIN[2]
        )
        # an ideal estimator: these tests check the autopilot's logic and conventions exactly;
        # the EKF-like noise has its own tests (tests/sim_bridge/test_px4_calibration.py)
        self.ap = Autopilot(
            self.identity, params=params, rng=np.random.default_rng(seed),
            ekf_warmup_s=ekf_warmup_s, noise=NO_NOISE if noise is None else noise,
        )
        self.spawn = np.array(spawn_enu_m, dtype=float)
        self.state = FleetState.at_rest(self.spawn[None, :])
        self.target = ControlTarget(1)
        self.now = 0.0
        self.dt = dt_s
        self.gcs = mavlink.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self.parser = mavlink.MAVLink(None)
        self.vehicle_codec = mavlink.MAVLink(None, srcSystem=instance + 1, srcComponent=1)
        self.log: list[tuple[float, Any]] = []  # (now_s, message) of everything the vehicle sent
        self.touchdown_s: float | None = None
        self.max_climb_m_s = 0.0

    # -- traffic -------------------------------------------------------------------------------
    def _record(self, msgs: list[Any]) -> list[Any]:
        for m in msgs:
            m.pack(self.vehicle_codec)  # must encode with real field types / ranges
            self.log.append((self.now, m))
        return msgs

    def send(self, msg: Any, src: tuple[int, int] = (GCS_SYS, GCS_COMP)) -> list[Any]:
        """Deliver ``msg`` from ``src`` (through a real encode/decode); returns the replies."""
        codec = self.gcs if src == (GCS_SYS, GCS_COMP) else mavlink.MAVLink(
            None, srcSystem=src[0], srcComponent=src[1]
        )
        decoded = self.parser.decode(bytearray(msg.pack(codec)))
        return self._record(self.ap.handle_message(decoded, self.now))

    def command(self, command: int, *params: float, target: tuple[int, int] = (1, 1)) -> Any:
        """COMMAND_LONG (missing params NaN, as MAVSDK sends them); returns the COMMAND_ACK."""
        p = list(params) + [NAN] * (7 - len(params))
        msg = mavlink.MAVLink_command_long_message(target[0], target[1], command, 0, *p)
        replies = self.send(msg)
        acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1, replies
        return acks[0]

    def setpoint_local(self, type_mask: int, pos: tuple[float, float, float] = (0, 0, 0),
                       vel: tuple[float, float, float] = (0, 0, 0),
                       acc: tuple[float, float, float] = (0, 0, 0), yaw: float = 0.0,
                       yaw_rate: float = 0.0, frame: int = 1) -> list[Any]:
        return self.send(mavlink.MAVLink_set_position_target_local_ned_message(
            int(self.now * 1000), 1, 1, frame, type_mask, *pos, *vel, *acc, yaw, yaw_rate))

    # -- time ----------------------------------------------------------------------------------
    def step(self, duration_s: float, on_tick: Callable[[Harness], None] | None = None,
             until: Callable[[Harness], bool] | None = None) -> list[Any]:
        """Advance ``duration_s`` (or until ``until`` holds); returns what the vehicle sent."""
        out: list[Any] = []
        end = self.now + duration_s - 1e-9
        while self.now < end:
            self.now = round(self.now + self.dt, 9)
            if on_tick is not None:
                on_tick(self)
            out.extend(self._record(self.ap.update(self.now, self.state, 0)))
            self.ap.write_target(self.target, 0)
            self._kinematics()
            if until is not None and until(self):
                break
        return out

    def _kinematics(self) -> None:
        """Move toward the target: velocity = feed-forward + 2/s * position error (<= 15 m/s)."""
        t, s = self.target, self.state
        p, v = s.pos_enu_m[0], s.vel_enu_m_s[0]
        ground = self.spawn[2]
        if not t.motors_on[0]:
            v[:2] = 0.0
            v[2] -= 9.81 * self.dt
            s.rotor_thrust_n[0] = 0.0
        else:
            s.rotor_thrust_n[0] = HOVER_THRUST_N
            if not math.isnan(t.thrust_norm[0]):  # attitude / idle: thrust 0.5 = hover
                v[:2] = 0.0
                v[2] += (t.thrust_norm[0] / 0.5 - 1.0) * 9.81 * self.dt
            else:
                v_des = np.zeros(3)
                for k in range(3):
                    ff = t.vel_enu_m_s[0, k]
                    ff = 0.0 if math.isnan(ff) else ff
                    pk = t.pos_enu_m[0, k]
                    v_des[k] = ff + (0.0 if math.isnan(pk) else 2.0 * (pk - p[k]))
                speed = np.linalg.norm(v_des)
                if speed > 15.0:
                    v_des *= 15.0 / speed
                v += (v_des - v) * min(1.0, self.dt / 0.1)
            if not math.isnan(t.yaw_enu_rad[0]):
                yaw = t.yaw_enu_rad[0]
                s.quat_wxyz[0] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        p += v * self.dt
        self.max_climb_m_s = max(self.max_climb_m_s, float(v[2]))
        if p[2] <= ground:
            if not s.on_ground[0]:
                self.touchdown_s = self.now
            p[2] = ground
            v[:] = 0.0
            s.on_ground[0] = True
        else:
            s.on_ground[0] = False

    # -- queries -------------------------------------------------------------------------------
    def of_type(self, name: str, since_s: float = -1.0) -> list[Any]:
        return [m for t, m in self.log if t >= since_s and m.get_type() == name]

    def texts(self, since_s: float = -1.0) -> list[str]:
        return [m.text for m in self.of_type("STATUSTEXT", since_s)]

    def heartbeat(self) -> Any:
        return self.ap.telemetry.heartbeat(self.now)

    @property
    def pos_ned(self) -> np.ndarray:
        p = self.state.pos_enu_m[0] - self.spawn
        return np.array([p[1], p[0], -p[2]])

    def wait_ekf(self) -> None:
        self.step(3.05)
        assert self.ap.ekf_valid

    def hover(self, alt_m: float = 2.5) -> None:
        """EKF valid, armed, taken off to alt_m above home and holding."""
        self.wait_ekf()
        self.ap.params.set("MIS_TAKEOFF_ALT", alt_m)
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF).result == 0
        assert self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        self.step(60.0, until=lambda h: h.ap.user_mode.name == "AUTO_LOITER")
        self.step(3.0)
        assert abs(-self.pos_ned[2] - alt_m) < 0.2


@pytest.fixture
def make_sim() -> Callable[..., Harness]:
    return Harness


@pytest.fixture
def sim() -> Harness:
    return Harness()
