"""Setpoints built from mission ENU through each vehicle's own origin, encoded on the wire."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vehicle_wire import px4_metres_per_metre, wire

from gcs_swarm.mavlink import Packer
from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.frames import VehicleFrame
from gcs_swarm.vehicles.params import ParamReader
from gcs_swarm.vehicles.setpoints import (
    AttitudeThrust,
    encode_ned_batch,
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


# --- the batch encoder: one numpy array of payloads, the bytes of pymavlink's messages ----

_F32_EDGES = [0.0, -0.0, 1e-45, -1e-40, 1.0000001, 3.4e38, -3.4e38, 123456.789]
_finite = st.one_of(st.sampled_from(_F32_EDGES),
                    st.floats(-3.4e38, 3.4e38, allow_nan=False, allow_infinity=False))


@st.composite
def _batches(draw: st.DrawFn) -> tuple[Any, ...]:
    n = draw(st.integers(1, 30))
    ids = draw(st.lists(st.integers(0, 255), min_size=n, max_size=n))
    vel = np.array(draw(st.lists(_finite, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    pos = acc = yaw = None
    if draw(st.booleans()):
        pos = np.array(draw(st.lists(_finite, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
        pos[np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))] = np.nan
    if draw(st.booleans()):
        acc = np.array(draw(st.lists(_finite, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    if draw(st.booleans()):
        yaw = draw(st.lists(_finite, min_size=n, max_size=n))
    return ids, draw(st.integers(0, 255)), draw(st.integers(0, 2**40)), vel, pos, yaw, acc


def _reference_messages(ids, comp, t_ms, vel, pos, yaw=None, acc=None):
    """What encode_ned_batch stands for: pymavlink's own messages with MAVSDK's masks (and
    PX4's per-axis mix for velocity + acceleration), velocity-only rows (no position, or a
    NaN one) with x, y, z zero."""
    out = []
    for k, sid in enumerate(ids):
        target = pos is not None and not math.isnan(pos[k][0])
        p = pos[k].tolist() if target else [0.0, 0.0, 0.0]
        a = acc[k].tolist() if acc is not None else [0.0, 0.0, 0.0]
        mask = 0x0DC0 if target else 0x0DC7
        if yaw is not None:
            mask &= ~0x0400  # yaw used
        if acc is not None:
            mask &= ~0x01C0  # acceleration used
        out.append(mavlink2.MAVLink_set_position_target_local_ned_message(
            t_ms & 0xFFFFFFFF, sid, comp, 1, mask, *p, *vel[k].tolist(), *a,
            0.0 if yaw is None else yaw[k], 0.0))
    return out


@settings(max_examples=300, deadline=None)
@given(_batches(), st.integers(0, 255))
def test_batch_setpoints_pack_to_pymavlinks_bytes(batch, seq0) -> None:
    ids, comp, t_ms, vel, pos, yaw, acc = batch
    packed = encode_ned_batch(ids, comp, t_ms, vel, pos, yaw, acc)
    ref = _reference_messages(ids, comp, t_ms, vel, pos, yaw, acc)
    mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
    want = []
    for k, m in enumerate(ref):
        mav.seq = (seq0 + k) & 0xFF  # pymavlink's pack leaves the sequence to its sender
        want.append(bytes(m.pack(mav)))
    many = Packer(245, 190)
    many.mav.seq = seq0
    assert many.pack_many(packed) == want
    one = Packer(245, 190)
    one.mav.seq = seq0
    assert [one.pack(m) for m in packed] == want
    for got, m in zip(packed, ref, strict=True):  # the message it stands for, field by field
        assert got.get_type() == m.get_type()
        rebuilt = got.message()
        for name in m.get_fieldnames():
            want = getattr(m, name)  # floats travel as float32
            np.testing.assert_array_equal(
                getattr(rebuilt, name), np.float32(want) if isinstance(want, float) else want,
                err_msg=name)


def test_batch_setpoints_are_signed_like_the_messages_they_stand_for() -> None:
    from gcs_swarm.mavlink import SigningKey

    key = SigningKey.from_hex("5a" * 32)
    vel = np.array([[1.5, -2.25, 0.125], [0.0, 0.0, -0.5]])
    pos = np.array([[10.0, 20.0, -3.0], [np.nan, np.nan, np.nan]])
    packed = encode_ned_batch([3, 4], 1, 777, vel, pos)
    ref = _reference_messages([3, 4], 1, 777, vel, pos)
    a = Packer(245, 190, signing_key=key, now_unix_s=1.7e9)
    b = Packer(245, 190, signing_key=key, now_unix_s=1.7e9)
    assert a.pack_many(packed) == [b.pack(m) for m in ref]
    with pytest.raises(ValueError, match="non-finite"):
        encode_ned_batch([3], 1, 0, np.array([[np.inf, 0.0, 0.0]]), None)
