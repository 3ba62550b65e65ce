"""HEARTBEAT encoding per mode, DO_SET_MODE decoding, arming rules, takeoff / land / RTL."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.modes import (
    NavState,
    UnsupportedAutoModeError,
    base_mode,
    custom_mode,
    decode_set_mode,
)

M = mavlink
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
HOLD_CUSTOM = 50593792


@pytest.mark.parametrize(
    ("state", "custom"),
    [
        (NavState.MANUAL, 65536),
        (NavState.ALTCTL, 131072),
        (NavState.POSCTL, 196608),
        (NavState.ORBIT, 16973824),
        (NavState.POSITION_SLOW, 33751040),
        (NavState.AUTO_MISSION, 67371008),
        (NavState.AUTO_LOITER, 50593792),
        (NavState.AUTO_RTL, 84148224),
        (NavState.AUTO_TAKEOFF, 33816576),
        (NavState.AUTO_LAND, 100925440),
        (NavState.DESCEND, 100925440),
        (NavState.AUTO_FOLLOW_TARGET, 134479872),
        (NavState.AUTO_PRECLAND, 151257088),
        (NavState.ACRO, 327680),
        (NavState.OFFBOARD, 393216),
        (NavState.STAB, 458752),
        (NavState.TERMINATION, 655360),
    ],
)
def test_custom_mode_matches_px4_table(state: NavState, custom: int) -> None:
    assert custom_mode(state) == custom


@pytest.mark.parametrize(
    ("state", "disarmed", "armed"),
    [
        (NavState.AUTO_LOITER, 29, 157),
        (NavState.AUTO_RTL, 29, 157),
        (NavState.DESCEND, 29, 157),
        (NavState.OFFBOARD, 17, 145),
        (NavState.POSCTL, 81, 209),
        (NavState.STAB, 81, 209),
        (NavState.MANUAL, 81, 209),
        (NavState.ACRO, 65, 193),
        (NavState.TERMINATION, 1, 129),
    ],
)
def test_base_mode_per_state(state: NavState, disarmed: int, armed: int) -> None:
    assert base_mode(state, False) == disarmed
    assert base_mode(state, True) == armed


def test_do_set_mode_decoding() -> None:
    assert decode_set_mode(1, 4, 3) == NavState.AUTO_LOITER
    assert decode_set_mode(129, 4, 3) == NavState.AUTO_LOITER  # armed flag ignored
    assert decode_set_mode(1, 4, 0) == NavState.AUTO_MISSION  # sub 0 -> MISSION
    assert decode_set_mode(1, 4, 2) == NavState.AUTO_TAKEOFF
    assert decode_set_mode(1, 4, 5) == NavState.AUTO_RTL
    assert decode_set_mode(1, 4, 6) == NavState.AUTO_LAND
    assert decode_set_mode(1, 6, 0) == NavState.OFFBOARD
    assert decode_set_mode(1, 3, 0) == NavState.POSCTL
    assert decode_set_mode(1, 7, 0) == NavState.STAB
    assert decode_set_mode(1, 9, 0) is None  # unknown main: no change
    with pytest.raises(UnsupportedAutoModeError):
        decode_set_mode(1, 4, 1)  # READY
    assert decode_set_mode(4, 0, 0) == NavState.AUTO_MISSION  # legacy AUTO flag
    assert decode_set_mode(64 | 8, 0, 0) == NavState.POSCTL
    assert decode_set_mode(64 | 16, 0, 0) == NavState.STAB
    assert decode_set_mode(64, 0, 0) == NavState.MANUAL
    assert decode_set_mode(0, 0, 0) is None
    assert decode_set_mode(math.nan, math.nan, math.nan) is None


def test_boot_heartbeat_is_px4_hold_standby(sim) -> None:
    out = sim.step(0.01)
    hb = [m for m in out if m.get_type() == "HEARTBEAT"]
    assert len(hb) == 1
    h = hb[0]
    fields = (h.type, h.autopilot, h.base_mode, h.custom_mode, h.system_status, h.mavlink_version)
    assert fields == (2, 12, 29, HOLD_CUSTOM, 3, 3)
    assert sim.ap.mode_name == "LOITER"


def test_arming_refused_until_position_valid_then_accepted(sim) -> None:
    sim.step(1.0)
    ack = sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == TEMP_REJECTED
    assert (ack.target_system, ack.target_component) == (245, 190)
    assert (ack.progress, ack.result_param2) == (0, 0)
    assert any(t.startswith("Arming denied") for t in sim.texts())
    status = sim.of_type("SYS_STATUS")[-1]
    assert not status.onboard_control_sensors_health & 0x10000000  # not armable
    assert not status.onboard_control_sensors_health & 0x20  # GPS not healthy yet
    assert sim.of_type("HOME_POSITION") == []
    assert sim.of_type("LOCAL_POSITION_NED") == []
    sim.step(2.5)
    status = sim.of_type("SYS_STATUS")[-1]
    assert status.onboard_control_sensors_health & 0x10000000
    assert status.onboard_control_sensors_present & 0x20
    assert status.onboard_control_sensors_health & 0x20
    assert sim.command(M.MAV_CMD_REQUEST_MESSAGE, 242).result == ACCEPTED
    assert len(sim.of_type("HOME_POSITION")) >= 1
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    hb = sim.step(1.0)
    hb = [m for m in hb if m.get_type() == "HEARTBEAT"][-1]
    assert (hb.base_mode, hb.system_status) == (157, 4)
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # already armed


def test_forced_arm_skips_checks_and_bad_param_is_unsupported(sim) -> None:
    sim.step(0.5)
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == ACCEPTED
    assert sim.ap.armed
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.3 + 2).result == UNSUPPORTED


def test_auto_disarm_ten_seconds_after_arming_without_takeoff(sim) -> None:
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    armed_at = sim.now
    sim.step(15.0, until=lambda h: not h.ap.armed)
    assert not sim.ap.armed
    assert abs(sim.now - armed_at - 10.0) < 0.2
    assert "Disarmed by auto preflight disarming" in sim.texts()


def test_disarm_in_air_refused_unless_forced(sim) -> None:
    sim.hover(2.5)
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == TEMP_REJECTED
    assert "Disarming denied: not landed" in sim.texts()
    assert sim.ap.armed
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == ACCEPTED
    assert not sim.ap.armed


def test_takeoff_climbs_to_mis_takeoff_alt_at_tko_speed_then_holds(sim) -> None:
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED  # accepted while disarmed
    assert sim.heartbeat().custom_mode == 33816576
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    t0 = sim.now
    sim.step(2.0)  # COM_SPOOLUP_TIME (1 s) on the ground, then the take-off ramp lifts off
    assert [m.landed_state for m in sim.of_type("EXTENDED_SYS_STATE", t0 + 1.5)][-1] == 3
    sim.step(30.0, until=lambda h: h.ap.user_mode == NavState.AUTO_LOITER)
    climb_s = sim.now - t0
    # COM_SPOOLUP_TIME 1 s, lift-off 1.86 s into the MPC_TKO_RAMP_T ramp (from -g/4 m/s to
    # 1.5 m/s over 3 s), 0.86 m until its end, then the Takeoff carrot's remaining 1.64 m to
    # MIS_TAKEOFF_ALT at 1.5 m/s and its braking: 5.3 s, +-0.5 s (real PX4 SIH: 6.1-7.2 s)
    assert 4.8 < climb_s < 5.8
    sim.step(3.0)
    assert abs(-sim.pos_ned[2] - 2.5) < 0.05
    assert sim.max_climb_m_s < 1.5 * 1.2
    hb = sim.heartbeat()
    assert (hb.base_mode, hb.custom_mode) == (157, HOLD_CUSTOM)
    assert sim.of_type("EXTENDED_SYS_STATE")[-1].landed_state == 2


def test_param_set_mis_takeoff_alt_changes_takeoff_height(sim) -> None:
    sim.wait_ekf()
    from sim_bridge.autopilot.params import REAL32

    echo = sim.send(M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 6.0, REAL32))
    assert echo[0].param_value == 6.0
    sim.command(M.MAV_CMD_NAV_TAKEOFF)
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim.step(30.0, until=lambda h: h.ap.user_mode == NavState.AUTO_LOITER)
    sim.step(3.0)
    assert abs(-sim.pos_ned[2] - 6.0) < 0.05


def test_takeoff_to_amsl_altitude_param7(sim) -> None:
    sim.wait_ekf()
    sim.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 488.0 + 4.0)
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim.step(30.0, until=lambda h: h.ap.user_mode == NavState.AUTO_LOITER)
    sim.step(3.0)
    assert abs(-sim.pos_ned[2] - 4.0) < 0.05


def test_land_detects_touchdown_and_disarms_two_seconds_later(sim) -> None:
    sim.hover(3.0)
    assert sim.command(M.MAV_CMD_NAV_LAND).result == ACCEPTED
    assert "Landing at current position" in sim.texts()
    assert sim.heartbeat().custom_mode == 100925440
    t0 = sim.now
    sim.step(2.0)
    # Descent below MPC_LAND_ALT2 at MPC_LAND_SPEED 0.7 m/s.
    vz = [m.vz for m in sim.of_type("LOCAL_POSITION_NED", t0 + 1.5)]
    assert all(0.6 < v < 0.8 for v in vz)
    assert sim.of_type("EXTENDED_SYS_STATE")[-1].landed_state == 4
    sim.step(20.0, until=lambda h: not h.ap.armed)
    assert sim.touchdown_s is not None
    assert abs(sim.now - sim.touchdown_s - 2.0) < 0.2
    landed_at = [t for t, m in sim.log
                 if m.get_type() == "STATUSTEXT" and m.text == "Landing detected"]
    assert abs(sim.now - landed_at[-1] - 2.0) < 0.05
    sim.step(1.0)
    hb = sim.heartbeat()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (29, HOLD_CUSTOM, 3)
    assert sim.of_type("EXTENDED_SYS_STATE")[-1].landed_state == 1


def test_rtl_climbs_returns_lands_and_disarms(make_sim) -> None:
    sim = make_sim(params={"RTL_RETURN_ALT": 10.0, "COM_DISARM_LAND": 1.0})
    sim.hover(3.0)
    # Fly 20 m north-east with DO_REPOSITION (COMMAND_INT, degE7).
    lat, lon, _ = sim.ap.geo.geodetic_from_ned(15.0, 12.0, 0.0)
    ack = sim.send(M.MAVLink_command_int_message(
        1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0,
        math.nan, round(lat * 1e7), round(lon * 1e7), 3.0))[-1]
    assert ack.result == ACCEPTED
    sim.step(15.0)
    assert abs(sim.pos_ned[0] - 15.0) < 0.2 and abs(sim.pos_ned[1] - 12.0) < 0.2
    assert abs(sim.pos_ned[2] + 3.0) < 0.2
    assert sim.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ACCEPTED
    assert sim.heartbeat().custom_mode == 84148224
    max_alt = 0.0
    at_home_alt = []

    def watch(h) -> None:
        nonlocal max_alt
        max_alt = max(max_alt, -h.pos_ned[2])
        if math.hypot(h.pos_ned[0], h.pos_ned[1]) < 0.5:
            at_home_alt.append(-h.pos_ned[2])

    sim.step(120.0, on_tick=watch, until=lambda h: not h.ap.armed)
    assert not sim.ap.armed
    assert 9.7 < max_alt < 10.5
    assert max(at_home_alt) > 9.0  # it arrived over home at return altitude, then descended
    assert math.hypot(sim.pos_ned[0], sim.pos_ned[1]) < 0.3
    assert sim.pos_ned[2] == pytest.approx(0.0)
    assert sim.ap.mode_name == "LOITER"


def test_mode_rejections(sim) -> None:
    sim.wait_ekf()
    for main, sub in ((3, 0), (2, 0), (7, 0), (1, 0)):  # need manual control
        assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, main, sub).result == TEMP_REJECTED
    assert any("is currently not available" in t for t in sim.texts())
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 0).result == TEMP_REJECTED  # MISSION
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == TEMP_REJECTED
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 1).result == TEMP_REJECTED  # READY
    assert "Unsupported auto mode" in sim.texts()
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 9, 0).result == ACCEPTED  # unknown main
    assert sim.heartbeat().custom_mode == HOLD_CUSTOM
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 129, 4, 2).result == ACCEPTED
    sim.step(1.0)
    assert [m.custom_mode for m in sim.of_type("HEARTBEAT")][-1] == 33816576


def test_auto_modes_rejected_before_position_valid(sim) -> None:
    sim.step(0.5)
    assert sim.command(M.MAV_CMD_NAV_TAKEOFF).result == TEMP_REJECTED
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 5).result == TEMP_REJECTED


def test_arming_prevented_in_land_mode(sim) -> None:
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 6).result == ACCEPTED
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == TEMP_REJECTED
    sim.step(0.3)
    assert not sim.of_type("SYS_STATUS")[-1].onboard_control_sensors_health & 0x10000000
