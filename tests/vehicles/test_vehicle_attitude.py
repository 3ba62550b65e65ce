"""Attitude setpoints and telemetry: mission ENU/FLU <-> each vehicle's NED/FRD, on the wire."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vehicle_wire import gps_origin, heartbeat, local_position, wire

from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.autopilots import strategy_for
from gcs_swarm.vehicles.frames import (
    VehicleFrame,
    quat_wxyz_from_rotmat,
    rotmat_from_quat_wxyz,
)
from gcs_swarm.vehicles.proxy import VehicleProxy
from gcs_swarm.vehicles.setpoints import attitude_setpoint, encode_setpoint

MISSION = Origin(47.397742, 8.545594, 488.0)
FRAME = VehicleFrame.between(Origin(47.397742, 8.545994, 488.5), MISSION)


def _yaw_pitch(yaw_rad: float, pitch_rad: float) -> np.ndarray:
    cy, sy, cp, sp = math.cos(yaw_rad), math.sin(yaw_rad), math.cos(pitch_rad), math.sin(pitch_rad)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return rz @ ry


def test_level_east_facing_enu_attitude_is_a_90_deg_yaw_in_ned() -> None:
    sp = attitude_setpoint(FRAME, np.eye(3), 0.59)
    msg = wire(encode_setpoint(sp, 2, 1, 777), 245, 190)
    assert msg.get_type() == "SET_ATTITUDE_TARGET"
    assert msg.type_mask == 0x07 and msg.target_system == 2 and msg.time_boot_ms == 777
    assert msg.thrust == pytest.approx(0.59)
    # body x east = NED (0, 1, 0): yaw +90 deg about down
    h = math.sqrt(0.5)
    assert np.abs(np.dot(msg.q, [h, 0, 0, h])) == pytest.approx(1.0, abs=1e-4)


def test_nose_down_pitch_towards_north_keeps_the_thrust_axis() -> None:
    # FLU z tilted towards north (ENU +y): the thrust pushes north
    rot = _yaw_pitch(math.pi / 2, 0.3)
    sp = attitude_setpoint(FRAME, rot, 0.7)
    r_ned_frd = rotmat_from_quat_wxyz(sp.quat_wxyz)[0]
    up_ned = -r_ned_frd[:, 2]  # FRD -z is the thrust direction
    thrust_enu = FRAME.rot_enu_from_ned @ up_ned  # a direction: the rotation alone
    np.testing.assert_allclose(thrust_enu, rot[:, 2], atol=1e-6)
    assert thrust_enu[1] > 0.25


def test_quaternion_rotmat_round_trip() -> None:
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, :1])
    np.testing.assert_allclose(quat_wxyz_from_rotmat(rotmat_from_quat_wxyz(q)), q, atol=1e-9)


def test_proxy_attitude_from_attitude_quaternion_in_the_mission_frame() -> None:
    v = VehicleProxy(3, strategy_for(12), MISSION)
    v.handle(heartbeat(3, 0), 0.0)
    v.handle(gps_origin(3, 47.397742, 8.545994, 488.5), 0.0)
    v.handle(local_position(3, (0.0, 0.0, -2.0)), 0.0)
    assert v.rot_enu_flu is None
    rot = _yaw_pitch(0.4, -0.2)
    q = quat_wxyz_from_rotmat(FRAME.rot_ned_frd_from_enu_flu(rot))[0]
    v.handle(wire(mavlink2.MAVLink_attitude_quaternion_message(10, *q, 0, 0, 0), 3), 0.1)
    assert v.rot_enu_flu is not None
    np.testing.assert_allclose(v.rot_enu_flu, rot, atol=1e-6)
