"""Setpoints built from mission ENU through each vehicle's own origin, encoded on the wire."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from vehicle_wire import px4_metres_per_metre, wire

from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.frames import VehicleFrame
from gcs_swarm.vehicles.params import ParamReader
from gcs_swarm.vehicles.setpoints import (
    AttitudeThrust,
    encode_setpoint,
    position_velocity_setpoint,
    velocity_setpoint,
)

MISSION = Origin(47.397742, 8.545594, 488.0)
FRAME_A = VehicleFrame.between(Origin(47.397742, 8.545994, 488.5), MISSION)
FRAME_B = VehicleFrame.between(Origin(47.398012, 8.545594, 487.2), MISSION)


def test_velocity_setpoint_on_the_wire_is_ned_with_mavsdk_masks() -> None:
    sp = velocity_setpoint(FRAME_A, [1.0, 2.0, 0.5])
    msg = wire(encode_setpoint(sp, 1, 1, 1234), 245, 190)
    assert msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert msg.coordinate_frame == 1 and msg.type_mask == 0x0DC7
    north, east = px4_metres_per_metre(47.397742, 488.5)  # FRAME_A's origin: PX4's metres
    assert (msg.vx, msg.vy, msg.vz) == pytest.approx((2.0 * north, 1.0 * east, -0.5), abs=1e-4)
    assert msg.target_system == 1 and msg.time_boot_ms == 1234
    with_yaw = encode_setpoint(velocity_setpoint(FRAME_A, [1.0, 0.0, 0.0], 0.0), 1, 1, 0)
    assert with_yaw.type_mask == 0x09C7 and with_yaw.yaw == pytest.approx(math.pi / 2, abs=1e-4)


def test_position_setpoint_targets_each_vehicles_own_ned() -> None:
    centroid = np.array([16.0, 20.0, 2.0])
    ff = np.array([1.0, 0.0, 0.0])
    msgs = [encode_setpoint(position_velocity_setpoint(f, centroid, ff), 1, 1, 0)
            for f in (FRAME_A, FRAME_B)]
    for msg, frame in zip(msgs, (FRAME_A, FRAME_B), strict=True):
        assert msg.type_mask == 0x0DC0
        assert frame.pos_enu_from_ned([msg.x, msg.y, msg.z]) == pytest.approx(centroid, abs=1e-4)
        _, east = px4_metres_per_metre(frame.vehicle_origin.lat_deg,
                                       frame.vehicle_origin.alt_m)  # PX4's metres
        assert (msg.vx, msg.vy) == pytest.approx((0.0, 1.0 * east), abs=1e-4)
    assert abs(msgs[0].y - msgs[1].y) > 25.0  # same target, different local numbers


def test_attitude_target_and_non_finite_rejected() -> None:
    msg = encode_setpoint(AttitudeThrust((1.0, 0.0, 0.0, 0.0), 1.4), 2, 1, 0)
    assert msg.get_type() == "SET_ATTITUDE_TARGET" and msg.thrust == 1.0
    assert msg.type_mask == 0x07
    with pytest.raises(ValueError):
        encode_setpoint(velocity_setpoint(FRAME_A, [math.nan, 0.0, 0.0]), 1, 1, 0)


def test_param_reader_decodes_bytewise_ints_and_times_out() -> None:
    reader = ParamReader(timeout_s=1.0, retries=2)
    loss_t, (req,) = reader.read(1, 1, "COM_OF_LOSS_T", 0.0)
    act, _ = reader.read(1, 1, "COM_OBL_RC_ACT", 0.0)
    lost, _ = reader.read(2, 1, "COM_OF_LOSS_T", 0.0)
    assert req.param_id == "COM_OF_LOSS_T" and req.param_index == -1
    reader.handle_value(wire(mavlink2.MAVLink_param_value_message(
        b"COM_OF_LOSS_T", 1.0, 9, 1000, 5), 1))
    as_float = struct.unpack("<f", struct.pack("<i", 4))[0]  # int 4 (Land), byte-wise
    reader.handle_value(wire(mavlink2.MAVLink_param_value_message(
        b"COM_OBL_RC_ACT", as_float, 6, 1000, 6), 1))
    assert loss_t.value == 1.0 and act.value == 4.0
    resent = [m for t in (1.0, 2.0, 3.0) for m in reader.poll(t)]
    assert len(resent) == 2 and lost.timed_out and lost.value is None
