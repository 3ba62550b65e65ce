"""Params, telemetry rates/fields, REQUEST_MESSAGE, generic commands, PING/TIMESYNC, missions."""

from __future__ import annotations

import math
import struct

import numpy as np
import pyproj
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.params import PARAM_SPECS, float_bits_from_int
from sim_bridge.autopilot.telemetry import FLIGHT_SW_VERSION


def _px4_geodetic(n_m: float, e_m: float) -> tuple[float, float]:
    """(lat, lon) PX4 gives a local point of the default origin: its map projection is PROJ's
    azimuthal equidistant projection on a sphere of 6 371 000 m."""
    aeqd = pyproj.Proj("+proj=aeqd +R=6371000 +lat_0=47.397742 +lon_0=8.545594 +units=m")
    lon, lat = aeqd(e_m, n_m, inverse=True)
    return lat, lon

M = mavlink
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
INT32, REAL32 = M.MAV_PARAM_TYPE_INT32, M.MAV_PARAM_TYPE_REAL32


def _int_bits(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


# -- parameters --------------------------------------------------------------------------------
def test_param_request_list_sends_every_param_with_count_and_index(sim) -> None:
    replies = sim.send(M.MAVLink_param_request_list_message(1, 1))
    assert len(replies) == len(PARAM_SPECS) > 40
    assert {m.param_count for m in replies} == {len(PARAM_SPECS)}
    assert [m.param_index for m in replies] == list(range(len(PARAM_SPECS)))
    by_name = {m.param_id: m for m in replies}
    assert by_name["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
    assert by_name["COM_OF_LOSS_T"].param_type == REAL32
    for name, value in (("COM_DISARM_LAND", 2.0), ("MIS_TAKEOFF_ALT", 2.5), ("RTL_RETURN_ALT", 60),
                        ("MPC_TKO_SPEED", 1.5), ("MPC_LAND_SPEED", 0.7), ("RTL_DESCEND_ALT", 30)):
        assert by_name[name].param_value == pytest.approx(value)
    for name, value in (("NAV_DLL_ACT", 0), ("COM_OBL_RC_ACT", 0), ("MAV_SYS_ID", 1),
                        ("COM_RC_IN_MODE", 1), ("MAV_TYPE", 2), ("SYS_FAILURE_EN", 0),
                        ("COM_DL_LOSS_T", 10), ("NAV_RCL_ACT", 2)):
        assert by_name[name].param_type == INT32
        assert _int_bits(by_name[name].param_value) == value  # byte-wise encoding


def test_param_read_by_name_and_index_and_unknown(make_sim) -> None:
    sim = make_sim(instance=4)
    (by_name,) = sim.send(M.MAVLink_param_request_read_message(5, 1, b"MAV_SYS_ID", -1))
    assert _int_bits(by_name.param_value) == 5
    (by_index,) = sim.send(M.MAVLink_param_request_read_message(5, 1, b"", by_name.param_index))
    assert by_index.param_id == "MAV_SYS_ID"
    assert sim.send(M.MAVLink_param_request_read_message(5, 1, b"NO_SUCH_PARAM", -1)) == []
    assert sim.send(M.MAVLink_param_request_read_message(3, 1, b"MAV_SYS_ID", -1)) == []


def test_param_set_int32_bytewise_and_real32(sim) -> None:
    (echo,) = sim.send(M.MAVLink_param_set_message(1, 1, b"NAV_DLL_ACT", float_bits_from_int(2),
                                                   INT32))
    assert echo.param_id == "NAV_DLL_ACT" and echo.param_type == INT32
    assert _int_bits(echo.param_value) == 2
    assert sim.ap.params["NAV_DLL_ACT"] == 2
    (echo,) = sim.send(M.MAVLink_param_set_message(1, 1, b"COM_DISARM_PRFLT", -1.0, REAL32))
    assert echo.param_value == -1.0
    # A negative int survives the NaN-patterned float field on the wire.
    (echo,) = sim.send(M.MAVLink_param_set_message(1, 1, b"COM_RCL_EXCEPT", float_bits_from_int(-1),
                                                   INT32))
    assert _int_bits(echo.param_value) == -1
    assert sim.send(M.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, REAL32)) == []


# -- telemetry ---------------------------------------------------------------------------------
def _rate(sim, name: str, since_s: float) -> float:
    return len(sim.of_type(name, since_s)) / (sim.now - since_s)


def test_default_stream_rates(sim) -> None:
    sim.wait_ekf()
    t0 = sim.now
    sim.step(10.0)
    expected = {"HEARTBEAT": 1, "SYS_STATUS": 5, "EXTENDED_SYS_STATE": 5, "ATTITUDE": 100,
                "ATTITUDE_QUATERNION": 50, "LOCAL_POSITION_NED": 30, "GLOBAL_POSITION_INT": 50,
                "GPS_RAW_INT": 5, "HOME_POSITION": 0.5, "ALTITUDE": 10, "BATTERY_STATUS": 0.5,
                "GPS_GLOBAL_ORIGIN": 1, "PING": 1, "SYSTEM_TIME": 1}
    for name, hz in expected.items():
        assert abs(len(sim.of_type(name, t0 + 1e-6)) - 10 * hz) <= 1, name
    assert sim.of_type("AUTOPILOT_VERSION") == []
    assert sim.of_type("POSITION_TARGET_LOCAL_NED") == []  # disarmed: no active target


def test_set_message_interval_changes_the_rate(sim) -> None:
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 200_000).result == ACCEPTED
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 1e6).result == ACCEPTED
    t0 = sim.now
    sim.step(10.0)
    assert abs(len(sim.of_type("LOCAL_POSITION_NED", t0)) - 50) <= 1
    assert abs(len(sim.of_type("EXTENDED_SYS_STATE", t0)) - 10) <= 1
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 32, -1).result == ACCEPTED
    t1 = sim.now
    sim.step(2.0)
    assert sim.of_type("LOCAL_POSITION_NED", t1 + 1e-6) == []
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 0).result == ACCEPTED
    t2 = sim.now
    sim.step(10.0)
    assert abs(len(sim.of_type("LOCAL_POSITION_NED", t2)) - 300) <= 1
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 26, 1e5).result == FAILED  # no stream
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, math.nan, 1e5).result == FAILED


def test_request_message_sends_message_then_ack(sim) -> None:
    sim.step(0.5)
    replies = sim.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148,
                                                      *[math.nan] * 6))
    assert [m.get_type() for m in replies] == ["AUTOPILOT_VERSION", "COMMAND_ACK"]
    av, ack = replies
    assert ack.result == ACCEPTED and ack.command == M.MAV_CMD_REQUEST_MESSAGE
    assert av.capabilities == 0xE8FF and av.flight_sw_version == FLIGHT_SW_VERSION == 0x011000FF
    assert sim.command(M.MAV_CMD_REQUEST_MESSAGE, 242).result == DENIED  # no home yet
    assert sim.command(M.MAV_CMD_REQUEST_MESSAGE, 9999).result == DENIED
    replies = sim.send(M.MAVLink_command_long_message(
        1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, *[0] * 6))
    assert [m.get_type() for m in replies] == ["AUTOPILOT_VERSION", "COMMAND_ACK"]
    other = replies[0].uid
    sim2_uid = av.uid
    assert other == sim2_uid


def test_autopilot_version_uid_differs_per_vehicle(make_sim) -> None:
    uids = set()
    for inst in (0, 1, 2):
        sim = make_sim(instance=inst)
        replies = sim.send(M.MAVLink_command_long_message(inst + 1, 1, M.MAV_CMD_REQUEST_MESSAGE,
                                                          0, 148, *[0] * 6))
        uids.add(replies[0].uid)
    assert len(uids) == 3


def test_telemetry_field_conventions(sim) -> None:
    sim.wait_ekf()
    # Put the vehicle 30 m north, 40 m east, 12 m up, moving north-east, nose east (ENU yaw 0).
    s = sim.state
    s.pos_enu_m[0] = sim.spawn + np.array([40.0, 30.0, 12.0])
    s.vel_enu_m_s[0] = [1.0, 2.0, -0.5]
    s.on_ground[0] = False
    s.quat_wxyz[0] = [1.0, 0.0, 0.0, 0.0]
    s.omega_body_rad_s[0] = [0.1, 0.2, 0.3]
    sim.ap.update(sim.now, sim.state, 0)
    now = sim.now
    tb = sim.ap.telemetry
    lpn = tb.local_position_ned(now)
    assert (lpn.x, lpn.y, lpn.z, lpn.vx, lpn.vy, lpn.vz) == pytest.approx((30, 40, -12, 2, 1, 0.5))
    gpi = tb.global_position_int(now)
    lat, lon = _px4_geodetic(30.0, 40.0)
    assert gpi.lat == round(lat * 1e7) and gpi.lon == round(lon * 1e7)
    assert gpi.alt == pytest.approx(500_000, abs=2)
    assert gpi.relative_alt == pytest.approx(12_000, abs=2)
    assert (gpi.vx, gpi.vy, gpi.vz) == (200, 100, 50)
    assert gpi.hdg == 9000  # nose east
    att = tb.attitude(now)
    assert att.yaw == pytest.approx(math.pi / 2) and att.roll == pytest.approx(0.0)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.1, -0.2, -0.3))
    aq = tb.attitude_quaternion(now)
    h = math.sqrt(0.5)
    assert (aq.q1, aq.q2, aq.q3, aq.q4) == pytest.approx((h, 0, 0, h))
    gps = tb.gps_raw_int(now)
    assert (gps.fix_type, gps.eph, gps.epv, gps.satellites_visible) == (3, 70, 110, 10)
    assert (gps.h_acc, gps.v_acc, gps.vel_acc) == (900, 1780, 400)
    assert abs(gps.lat - gpi.lat) < 200 and abs(gps.alt - gpi.alt) < 5000  # noisy, within metres
    home = tb.home_position(now)
    assert (home.x, home.y, home.z) == pytest.approx((0.0, 0.0, 0.0))
    assert home.altitude == 488_000 and home.latitude == round(47.397742e7)
    origin = tb.gps_global_origin(now)
    assert (origin.latitude, origin.longitude, origin.altitude) == (473977420, 85455940, 488000)
    alt_msg = tb.altitude(now)
    # Tangent-plane "up" 50 m from the origin is 0.2 mm higher above the ellipsoid.
    assert alt_msg.altitude_relative == pytest.approx(12.0, abs=1e-3)
    assert alt_msg.altitude_local == 12.0
    status = tb.sys_status(now)
    assert status.onboard_control_sensors_present == 0x0200402F
    assert status.onboard_control_sensors_health == 0x1320C83F
    assert status.voltage_battery == 16200 and status.battery_remaining == 100
    bat = tb.battery_status(now)
    assert bat.voltages[0] == 16200 and bat.voltages[1] == 65535 and bat.charge_state == 1
    assert (bat.id, bat.battery_function, bat.type, bat.temperature) == (0, 1, 1, 32767)
    ess = tb.extended_sys_state(now)
    assert (ess.vtol_state, ess.landed_state) == (0, 1)
    st = tb.system_time(now)
    assert st.time_boot_ms == round(now * 1000)
    assert st.time_unix_usec == round((1_735_689_600 + now) * 1e6)


def test_every_message_type_roundtrips_through_pymavlink(sim) -> None:
    sim.hover(2.5)
    sim.command(M.MAV_CMD_REQUEST_MESSAGE, 148)
    sim.send(M.MAVLink_ping_message(123, 7, 0, 0))
    sim.send(M.MAVLink_timesync_message(0, 55))
    sim.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    sim.step(2.0)
    encoder = M.MAVLink(None, srcSystem=1, srcComponent=1)
    decoder = M.MAVLink(None)
    seen = {}
    for _, msg in sim.log:
        seen.setdefault(msg.get_type(), msg)
    assert {"HEARTBEAT", "SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "HOME_POSITION",
            "AUTOPILOT_VERSION", "COMMAND_ACK", "STATUSTEXT", "PING", "TIMESYNC", "MISSION_COUNT",
            "POSITION_TARGET_LOCAL_NED", "BATTERY_STATUS", "VFR_HUD"} <= set(seen)
    for name, msg in seen.items():
        decoded = decoder.decode(bytearray(msg.pack(encoder)))
        assert decoded.get_type() == name
        for field in msg.get_fieldnames():
            a, b = getattr(msg, field), getattr(decoded, field)
            if isinstance(a, float):
                assert (math.isnan(a) and math.isnan(b)) or b == pytest.approx(a, rel=1e-6), field
            elif isinstance(a, bytes):
                assert b == a.decode(), field
            elif isinstance(a, list):
                assert list(b) == pytest.approx(a, rel=1e-6), field
            else:
                assert b == a, (name, field)


# -- generic commands and small protocols ------------------------------------------------------
def test_command_addressing(sim) -> None:
    ack = sim.command(31000)  # unknown command
    fields = (ack.result, ack.command, ack.target_system, ack.target_component)
    assert fields == (UNSUPPORTED, 31000, 245, 190)
    assert sim.command(31000, target=(0, 0)).result == UNSUPPORTED  # broadcast accepted too
    other = M.MAVLink_command_long_message(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, *[0] * 6)
    assert sim.send(other) == []
    wrong_comp = M.MAVLink_command_long_message(1, 154, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1,
                                                *[0] * 6)
    assert sim.send(wrong_comp) == []
    cint = sim.send(M.MAVLink_command_int_message(1, 1, 0, 31000, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert cint[-1].result == UNSUPPORTED


def test_ping_and_timesync_replies(sim) -> None:
    sim.step(1.0)
    (pong,) = sim.send(M.MAVLink_ping_message(987654, 42, 0, 0))
    assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == (987654, 42,
                                                                                    245, 190)
    assert sim.send(M.MAVLink_ping_message(1, 1, 1, 1)) == []  # a response to our ping
    (ts,) = sim.send(M.MAVLink_timesync_message(0, 123456789))
    assert ts.ts1 == 123456789 and ts.tc1 == pytest.approx(sim.now * 1e9, rel=1e-9)
    assert sim.send(M.MAVLink_timesync_message(5, 6)) == []


def test_mission_request_list_answers_count_zero_per_type(sim) -> None:
    for mission_type in (0, 1, 2):
        (count,) = sim.send(M.MAVLink_mission_request_list_message(1, 1, mission_type))
        assert (count.count, count.mission_type, count.target_system) == (0, mission_type, 245)


def test_reposition_needs_change_mode_flag(sim) -> None:
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_DO_REPOSITION, -1, 0).result == UNSUPPORTED
    assert sim.command(M.MAV_CMD_DO_REPOSITION, -1, math.nan).result == UNSUPPORTED
    assert sim.command(M.MAV_CMD_DO_REPOSITION, -1, 3).result == UNSUPPORTED
    assert sim.command(M.MAV_CMD_DO_REPOSITION, -1, 1).result == ACCEPTED


def test_set_home(sim) -> None:
    assert sim.command(M.MAV_CMD_DO_SET_HOME, 1).result == DENIED  # no position yet
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, math.nan, math.nan, math.nan).result \
        == DENIED
    lat, lon = _px4_geodetic(10.0, -5.0)
    # COMMAND_LONG carries lat/lon as float32 (about 0.5 m resolution) ...
    assert sim.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, 490.0).result == ACCEPTED
    home = sim.ap.telemetry.home_position(sim.now)
    assert (home.x, home.y, home.z) == pytest.approx((10.0, -5.0, -2.0), abs=0.5)
    # ... COMMAND_INT as degE7.
    (ack,) = sim.send(M.MAVLink_command_int_message(1, 1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_SET_HOME,
                                                   0, 0, 0, 0, 0, 0, round(lat * 1e7),
                                                   round(lon * 1e7), 490.0))
    assert ack.result == ACCEPTED
    home = sim.ap.telemetry.home_position(sim.now)
    assert (home.x, home.y, home.z) == pytest.approx((10.0, -5.0, -2.0), abs=0.02)
    sim.ap.params.set("COM_HOME_EN", 0)
    assert sim.command(M.MAV_CMD_DO_SET_HOME, 1).result == DENIED


def test_flight_termination_and_reboot(sim) -> None:
    sim.wait_ekf()
    assert sim.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == DENIED  # disarmed
    sim.hover(2.5)
    assert sim.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == DENIED  # armed
    assert sim.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == ACCEPTED
    sim.step(0.05)
    assert not sim.target.motors_on[0]
    hb = sim.heartbeat()
    # MAVLink numbers FLIGHT_TERMINATION 8 and POWEROFF 7 (px4-mavlink.md has them swapped).
    assert M.MAV_STATE_FLIGHT_TERMINATION == 8
    assert (hb.custom_mode, hb.system_status) == (655360, M.MAV_STATE_FLIGHT_TERMINATION)
    sim.step(3.0)
    assert sim.pos_ned[2] == 0.0  # fell
    sim.ap.disarm(sim.now, forced=True)
    assert sim.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == ACCEPTED
    rebooted_at = sim.now
    out = sim.step(0.5)
    hb = next(m for m in out if m.get_type() == "HEARTBEAT")
    assert (hb.custom_mode, hb.system_status) == (50593792, 3)
    assert sim.of_type("ATTITUDE")[-1].time_boot_ms == pytest.approx((sim.now - rebooted_at) * 1e3)
    assert not sim.ap.ekf_valid
