"""Offboard entry, setpoint decoding (type_mask, frames), frame conversion, offboard loss."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.frames import (
    euler_from_quat,
    quat_enu_flu_from_ned_frd,
    quat_mul,
    quat_ned_frd_from_enu_flu,
    rotate,
)
from sim_bridge.autopilot.setpoints import (
    SetpointRejectedError,
    decode_attitude,
    decode_local_ned,
    write_enu,
)
from sim_bridge.flight.types import ControlTarget

M = mavlink
ACCEPTED, TEMP_REJECTED = 0, 1
OFFBOARD_CUSTOM, RTL_CUSTOM, LAND_CUSTOM = 393216, 84148224, 100925440
POSCTL_CUSTOM = 3 << 16
POS_YAW, VEL_YAW, POS_VEL, ACC_ONLY, VEL_BODY = 2552, 2503, 2496, 3135, 1479
LEVEL = (1.0, 0.0, 0.0, 0.0)


def _sp(mask: int, frame: int = 1, pos=(1.0, 2.0, -3.0), vel=(0.5, -0.5, 0.2),
        acc=(0.1, 0.2, 0.3), yaw=0.7, yaw_rate=0.1):
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, yaw_rate)


def _isnan3(v) -> bool:
    return all(math.isnan(x) for x in v)


# -- decoding (pure) ---------------------------------------------------------------------------
def test_type_masks_mavsdk_sends() -> None:
    sp = decode_local_ned(_sp(POS_YAW), LEVEL)
    assert sp.pos_ned_m == (1.0, 2.0, -3.0) and _isnan3(sp.vel_ned_m_s) and _isnan3(sp.acc_ned_m_s2)
    assert sp.yaw_ned_rad == pytest.approx(0.7) and math.isnan(sp.yaw_rate_rad_s)
    sp = decode_local_ned(_sp(VEL_YAW), LEVEL)
    assert _isnan3(sp.pos_ned_m) and sp.vel_ned_m_s == pytest.approx((0.5, -0.5, 0.2))
    sp = decode_local_ned(_sp(POS_VEL), LEVEL)
    assert sp.pos_ned_m == (1.0, 2.0, -3.0) and sp.vel_ned_m_s == pytest.approx((0.5, -0.5, 0.2))
    sp = decode_local_ned(_sp(ACC_ONLY), LEVEL)
    assert _isnan3(sp.pos_ned_m) and _isnan3(sp.vel_ned_m_s)
    assert sp.acc_ned_m_s2 == pytest.approx((0.1, 0.2, 0.3))
    assert math.isnan(sp.yaw_ned_rad) and math.isnan(sp.yaw_rate_rad_s)
    # Per-axis mixing: x/y velocity + z position.
    sp = decode_local_ned(_sp(0b1111_1110_0011), LEVEL)
    assert math.isnan(sp.pos_ned_m[0]) and sp.pos_ned_m[2] == -3.0
    assert sp.vel_ned_m_s[:2] == pytest.approx((0.5, -0.5)) and math.isnan(sp.vel_ned_m_s[2])


def test_force_bit_rejected_with_acceleration_and_empty_setpoints_dropped() -> None:
    with pytest.raises(SetpointRejectedError):
        decode_local_ned(_sp(ACC_ONLY | 512), LEVEL)
    decode_local_ned(_sp(POS_YAW | 512), LEVEL)  # force bit without acceleration: fine
    with pytest.raises(SetpointRejectedError) as err:
        decode_local_ned(_sp(0b1_1111_1111), LEVEL)
    assert err.value.statustext is None


@pytest.mark.parametrize("frame", [0, 7, 9, 12])
def test_other_frames_rejected_with_statustext(frame: int) -> None:
    with pytest.raises(SetpointRejectedError) as err:
        decode_local_ned(_sp(POS_YAW, frame=frame), LEVEL)
    assert err.value.statustext == f"coordinate frame {frame} unsupported"


def test_body_ned_rotates_velocity_by_yaw_and_acceleration_by_attitude() -> None:
    yaw90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))  # facing east (NED)
    pitch = math.radians(30)
    q = quat_mul(yaw90, (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0))
    msg = _sp(VEL_BODY, frame=8, vel=(1.0, 0.0, 0.5), acc=(1.0, 0.0, 0.0))
    sp = decode_local_ned(msg, q)
    assert _isnan3(sp.pos_ned_m)
    # Forward 1 m/s while facing east = east 1 m/s; vz stays world-down (yaw only).
    assert sp.vel_ned_m_s == pytest.approx((0.0, 1.0, 0.5), abs=1e-9)
    assert sp.yaw_rate_rad_s == pytest.approx(0.1) and math.isnan(sp.yaw_ned_rad)
    sp = decode_local_ned(_sp(0b1100_0011_1111, frame=8, acc=(1.0, 0.0, 0.0)), q)
    # Forward acceleration of a nose-up (30 deg) body facing east: east cos30, up sin30.
    assert sp.acc_ned_m_s2 == pytest.approx((0.0, math.cos(pitch), -math.sin(pitch)), abs=1e-9)
    with pytest.raises(SetpointRejectedError):  # position is ignored in BODY_NED: nothing left
        decode_local_ned(_sp(POS_YAW, frame=8), q)


def test_write_enu_converts_local_ned_to_world_enu() -> None:
    target = ControlTarget(3)
    sp = decode_local_ned(_sp(POS_VEL, pos=(5.0, 2.0, -3.0), vel=(1.0, 0.5, -0.2)), LEVEL)
    write_enu(sp, (100.0, -40.0, 1.0), target, 1, hold_yaw_ned_rad=0.0)
    assert target.pos_enu_m[1] == pytest.approx((102.0, -35.0, 4.0))
    assert target.vel_enu_m_s[1] == pytest.approx((0.5, 1.0, 0.2))
    assert target.yaw_enu_rad[1] == pytest.approx(math.pi / 2 - 0.7)
    assert np.isnan(target.pos_enu_m[0]).all()  # other rows untouched
    sp = decode_local_ned(_sp(VEL_BODY, frame=8), LEVEL)
    write_enu(sp, (0.0, 0.0, 0.0), target, 2, hold_yaw_ned_rad=0.0)
    assert target.yaw_rate_rad_s[2] == pytest.approx(-0.1)  # +cw (NED) = -ccw (ENU)
    assert math.isnan(target.yaw_enu_rad[2])
    sp = decode_local_ned(_sp(0b1101_1111_1000), LEVEL)  # no yaw, no yaw rate: hold
    write_enu(sp, (0.0, 0.0, 0.0), target, 0, hold_yaw_ned_rad=math.pi / 2)
    assert target.yaw_enu_rad[0] == pytest.approx(0.0)


def test_attitude_target_quaternion_and_rates_conversion() -> None:
    # Level, nose north (NED/FRD identity) = ENU/FLU yaw +90 deg.
    h = math.sqrt(0.5)
    assert quat_enu_flu_from_ned_frd(LEVEL) == pytest.approx((h, 0.0, 0.0, h))
    # Nose east in NED = ENU identity.
    assert quat_enu_flu_from_ned_frd((h, 0.0, 0.0, h)) == pytest.approx(LEVEL, abs=1e-12)
    # 10 deg right-wing-down roll, nose north: ENU yaw 90 then the same roll about forward.
    r = math.radians(10)
    q_ned = (math.cos(r / 2), math.sin(r / 2), 0.0, 0.0)
    expected = quat_mul((h, 0.0, 0.0, h), (math.cos(r / 2), math.sin(r / 2), 0.0, 0.0))
    assert quat_enu_flu_from_ned_frd(q_ned) == pytest.approx(expected)
    msg = M.MAVLink_set_attitude_target_message(0, 1, 1, 0b0000_0111, list(q_ned), 0, 0, 0, 0.6)
    sp = decode_attitude(msg)
    assert sp.is_attitude and sp.thrust_norm == pytest.approx(0.6)
    target = ControlTarget(1)
    write_enu(sp, (0.0, 0.0, 0.0), target, 0, 0.0)
    assert target.attitude_quat_wxyz[0] == pytest.approx(expected)
    assert np.isnan(target.pos_enu_m[0]).all() and np.isnan(target.body_rate_rad_s[0]).all()
    # Attitude ignored (bit 7): body rates FRD (p, q, r) -> FLU (p, -q, -r).
    msg = M.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0.1, 0.2, 0.3, 0.5)
    write_enu(decode_attitude(msg), (0.0, 0.0, 0.0), target, 0, 0.0)
    assert target.body_rate_rad_s[0] == pytest.approx((0.1, -0.2, -0.3))
    assert np.isnan(target.attitude_quat_wxyz[0]).all()
    with pytest.raises(SetpointRejectedError):
        decode_attitude(M.MAVLink_set_attitude_target_message(0, 1, 1, 128 | 7, [1, 0, 0, 0],
                                                              0, 0, 0, 0.5))


def test_quaternion_conversion_is_a_consistent_frame_change() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = tuple(q)
        q_ned = quat_ned_frd_from_enu_flu(q)
        back = quat_enu_flu_from_ned_frd(q_ned)
        assert np.allclose(back, q) or np.allclose(back, -np.array(q))
        v_flu = tuple(rng.normal(size=3))
        v_enu = rotate(q, v_flu)
        v_ned = rotate(q_ned, (v_flu[0], -v_flu[1], -v_flu[2]))
        assert v_ned == pytest.approx((v_enu[1], v_enu[0], -v_enu[2]))
    # Heading: ENU yaw 0 (facing east) reads as NED yaw +90 deg in ATTITUDE.
    assert euler_from_quat(quat_ned_frd_from_enu_flu(LEVEL))[2] == pytest.approx(math.pi / 2)


# -- on the vehicle ----------------------------------------------------------------------------
def _stream(mask: int = POS_YAW, pos=(0.0, 0.0, -2.0), rate_hz: float = 20.0):
    period = round(100 / rate_hz)

    def tick(h) -> None:
        if round(h.now * 100) % period == 0:
            h.setpoint_local(mask, pos=pos)

    return tick


def test_offboard_refused_without_recent_setpoint_accepted_with_one(sim) -> None:
    sim.hover(2.5)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == TEMP_REJECTED
    assert "Switching to Offboard is currently not available" in sim.texts()
    sim.setpoint_local(POS_YAW, pos=(0.0, 0.0, -2.5))
    sim.step(1.2)  # older than COM_OF_LOSS_T
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == TEMP_REJECTED
    sim.setpoint_local(7, frame=7)  # rejected frame: does not refresh the signal
    assert sim.texts()[-1] == "coordinate frame 7 unsupported"
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == TEMP_REJECTED
    sim.setpoint_local(POS_YAW, pos=(0.0, 0.0, -2.5))
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 129, 6, 0).result == ACCEPTED
    hb = sim.heartbeat()
    assert (hb.base_mode, hb.custom_mode) == (145, OFFBOARD_CUSTOM)


def test_setpoints_only_applied_in_offboard_and_fly_to_target(sim) -> None:
    sim.hover(2.5)
    goal = (5.0, 0.0, -3.0)  # 5 m north, 3 m up
    tick = _stream(pos=goal)
    sim.step(1.0, on_tick=tick)
    assert abs(sim.pos_ned[0]) < 0.05  # still holding: setpoints only keep the signal alive
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    sim.step(10.0, on_tick=tick)
    assert np.linalg.norm(sim.pos_ned - np.array(goal)) < 0.05
    # ControlTarget in world ENU: spawn + (east, north, -down).
    assert sim.target.pos_enu_m[0] == pytest.approx(sim.spawn + np.array([0.0, 5.0, 3.0]))
    echo = sim.of_type("POSITION_TARGET_LOCAL_NED")[-1]
    assert (echo.x, echo.y, echo.z, echo.coordinate_frame) == pytest.approx((5.0, 0.0, -3.0, 1))
    assert echo.type_mask & 0b111 == 0 and echo.type_mask & 0b111000 == 0b111000
    lpn = sim.of_type("LOCAL_POSITION_NED")[-1]
    assert (lpn.x, lpn.y, lpn.z) == pytest.approx(goal, abs=0.05)


def test_offboard_loss_falls_back_to_position_after_com_of_loss_t_then_resumes(sim) -> None:
    # PX4 v1.16 SIH without RC or joystick (measured on ../shared/px4-sitl): COM_OBL_RC_ACT 0
    # -> POSCTL, not Return
    sim.hover(2.5)
    tick = _stream(pos=(0.0, 0.0, -2.5))
    sim.step(0.5, on_tick=tick)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    sim.step(2.0, on_tick=tick)
    last_sp = sim.now
    sim.step(3.0, until=lambda h: h.ap.nav_state.name == "POSCTL")
    switch_s = sim.now
    assert abs(switch_s - last_sp - 1.0) < 0.2  # PX4's log: 1.1 s with COM_OF_LOSS_T 1 s
    assert "Failsafe: no offboard signal, activating Position" in sim.texts(last_sp)
    sim.step(1.2)  # the next 1 Hz HEARTBEAT
    hb = [m for m in sim.of_type("HEARTBEAT", switch_s + 0.2)][-1]
    assert (hb.custom_mode, hb.system_status, hb.base_mode) == (POSCTL_CUSTOM, 5, 209)
    assert sim.ap.user_mode.name == "OFFBOARD"  # user intention unchanged
    sim.step(1.0, on_tick=tick)
    hb = sim.heartbeat()
    assert (hb.custom_mode, hb.system_status) == (OFFBOARD_CUSTOM, 4)


def test_com_of_loss_t_and_com_obl_rc_act_take_effect(make_sim) -> None:
    sim = make_sim(params={"COM_OBL_RC_ACT": 4})
    sim.hover(2.5)
    tick = _stream(pos=(0.0, 0.0, -2.5))
    sim.step(0.3, on_tick=tick)
    sim.send(M.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 2.5, M.MAV_PARAM_TYPE_REAL32))
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    sim.step(1.0, on_tick=tick)
    last_sp = sim.now
    sim.step(5.0, until=lambda h: h.ap.nav_state.name != "OFFBOARD")
    assert abs(sim.now - last_sp - 2.5) < 0.2
    assert sim.ap.nav_state.name == "AUTO_LAND"
    assert "Failsafe: no offboard signal, activating Land" in sim.texts(last_sp)


def test_offboard_attitude_setpoint_drives_control_target(sim) -> None:
    sim.hover(2.5)
    q = (1.0, 0.0, 0.0, 0.0)

    def tick(h) -> None:
        if round(h.now * 100) % 5 == 0:
            h.send(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, list(q), 0, 0, 0, 0.5))

    sim.step(0.2, on_tick=tick)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    sim.step(0.5, on_tick=tick)
    h = math.sqrt(0.5)
    assert sim.target.attitude_quat_wxyz[0] == pytest.approx((h, 0, 0, h))
    assert sim.target.thrust_norm[0] == pytest.approx(0.5)
    assert np.isnan(sim.target.pos_enu_m[0]).all()
    at = sim.of_type("ATTITUDE_TARGET")[-1]
    assert at.thrust == pytest.approx(0.5) and at.q == pytest.approx([1, 0, 0, 0])
