"""Battery, geofence and data-link failsafes; failure injection (command and scheduled)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.battery import Battery
from sim_bridge.autopilot.failures import (
    Failure,
    FailureKind,
)

M = mavlink
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3


def _gcs_heartbeat(h) -> None:
    if round(h.now * 100) % 100 == 0:
        h.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))


def _offboard_hold(h, pos=(0.0, 0.0, -3.0)):
    def tick(hh) -> None:
        if round(hh.now * 100) % 5 == 0:
            hh.setpoint_local(2552, pos=pos)

    return tick


def test_battery_model_hover_endurance_and_voltage() -> None:
    bat = Battery(5000.0, 4, 4.05, 3.6)
    assert bat.voltage_v == pytest.approx(16.2)
    hover = (1.5 * 9.81 / 4,) * 4
    for _ in range(600):
        bat.drain(hover, True, 1.0)  # 10 minutes of hover
    assert 9.0 < bat.current_a < 13.0  # ~170 W at ~15.5 V
    endurance_min = 10.0 / (1.0 - bat.remaining)
    assert 20.0 < endurance_min < 35.0
    assert 14.4 < bat.voltage_v < 16.2


def test_battery_warnings_and_return_then_land(make_sim) -> None:
    sim = make_sim(params={"COM_LOW_BAT_ACT": 3, "COM_FAIL_ACT_T": 0.0})
    sim.hover(3.0)
    sim.ap.battery.capacity_mah = 200.0  # ~1.6 %/s at hover current
    sim.ap.inject(Failure(FailureKind.BATTERY, 0.16), sim.now)
    t0 = sim.now
    sim.step(2.0)
    assert "Low battery level! Return advised" in sim.texts(t0)
    assert sim.ap.nav_state.name == "AUTO_LOITER"  # low: warning only
    sim.step(10.0, until=lambda h: h.ap.nav_state.name == "AUTO_RTL")
    assert sim.ap.battery.remaining < 0.07
    assert "Critical battery level!" in sim.texts(t0)
    assert "Failsafe: critical battery, activating Return" in sim.texts(t0)
    assert sim.heartbeat().system_status == 5
    sim.step(10.0, until=lambda h: h.ap.nav_state.name == "AUTO_LAND")
    assert sim.ap.battery.remaining < 0.05
    assert "Failsafe: battery emergency, activating Land" in sim.texts(t0)
    status = sim.ap.telemetry.battery_status(sim.now)
    assert status.charge_state == M.MAV_BATTERY_CHARGE_STATE_EMERGENCY
    assert sim.ap.telemetry.sys_status(sim.now).battery_remaining <= 5


def test_battery_default_action_is_warning_only(sim) -> None:
    sim.hover(3.0)
    sim.ap.inject(Failure(FailureKind.BATTERY, 0.04), sim.now)
    t0 = sim.now
    sim.step(1.0)
    assert "Dangerously low battery level!" in sim.texts(t0)
    assert sim.ap.nav_state.name == "AUTO_LOITER"
    assert not any(t.startswith("Failsafe") for t in sim.texts(t0))


def test_deferrable_failsafe_holds_com_fail_act_t_first(make_sim) -> None:
    sim = make_sim(params={"COM_LOW_BAT_ACT": 2})  # land at critical; COM_FAIL_ACT_T 5 s
    sim.hover(3.0)
    tick = _offboard_hold(sim, (0.0, 0.0, -3.0))
    sim.step(0.2, on_tick=tick)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    sim.ap.inject(Failure(FailureKind.BATTERY, 0.06), sim.now)
    t0 = sim.now
    sim.step(0.1, on_tick=tick)
    assert sim.ap.nav_state.name == "AUTO_LOITER"
    assert "Failsafe: critical battery, activating Land in 5 s" in sim.texts(t0)
    sim.step(6.0, on_tick=tick, until=lambda h: h.ap.nav_state.name == "AUTO_LAND")
    assert abs(sim.now - t0 - 5.0) < 0.1


def test_geofence_return(make_sim) -> None:
    sim = make_sim(params={"GF_MAX_HOR_DIST": 10.0, "GF_ACTION": 3})
    sim.hover(3.0)
    tick = _offboard_hold(sim, (20.0, 0.0, -3.0))
    sim.step(0.2, on_tick=tick)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    t0 = sim.now
    sim.step(20.0, on_tick=tick, until=lambda h: h.ap.nav_state.name == "AUTO_RTL")
    assert sim.ap.nav_state.name == "AUTO_RTL"
    assert 10.0 < sim.pos_ned[0] < 11.0
    assert "Geofence violated" in sim.texts(t0)
    assert "Failsafe: geofence violation, activating Return" in sim.texts(t0)
    sim.step(2.0, on_tick=tick)  # Return clears only on a mode change: setpoints don't matter
    assert sim.ap.nav_state.name == "AUTO_RTL"


def test_geofence_warning_only(make_sim) -> None:
    sim = make_sim(params={"GF_MAX_VER_DIST": 5.0, "GF_ACTION": 1})
    sim.hover(3.0)
    tick = _offboard_hold(sim, (0.0, 0.0, -8.0))
    sim.step(0.2, on_tick=tick)
    sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    t0 = sim.now
    sim.step(8.0, on_tick=tick)
    assert "Geofence violated" in sim.texts(t0)
    assert sim.ap.nav_state.name == "OFFBOARD"
    assert sim.pos_ned[2] == pytest.approx(-8.0, abs=0.05)


def test_data_link_loss_return_after_com_dl_loss_t(make_sim) -> None:
    sim = make_sim(params={"NAV_DLL_ACT": 2, "COM_FAIL_ACT_T": 0.0})
    sim.hover(3.0)
    sim.step(3.0, on_tick=_gcs_heartbeat)
    last_hb = math.floor(sim.now + 1e-9)  # the GCS heartbeat went out at the last whole second
    sim.step(15.0, until=lambda h: h.ap.nav_state.name == "AUTO_RTL")
    assert sim.ap.nav_state.name == "AUTO_RTL"
    assert abs(sim.now - last_hb - 10.0) < 0.05
    assert "Connection to ground station lost" in sim.texts(last_hb)
    sim.step(2.0, on_tick=_gcs_heartbeat)  # link back: Return persists until a mode change
    assert "Data link regained" in sim.texts(last_hb)
    assert sim.ap.nav_state.name == "AUTO_RTL"


def test_data_link_loss_hold_clears_when_link_returns(make_sim) -> None:
    sim = make_sim(params={"NAV_DLL_ACT": 1})
    sim.hover(3.0)
    tick = _offboard_hold(sim, (0.0, 0.0, -3.0))

    def both(h) -> None:
        tick(h)
        _gcs_heartbeat(h)

    sim.step(2.0, on_tick=both)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == ACCEPTED
    sim.step(12.0, on_tick=tick, until=lambda h: h.ap.nav_state.name == "AUTO_LOITER")
    assert sim.ap.nav_state.name == "AUTO_LOITER"
    sim.step(1.5, on_tick=both)
    assert sim.ap.nav_state.name == "OFFBOARD"


def test_data_link_loss_disabled_by_default(sim) -> None:
    sim.hover(3.0)
    sim.step(2.0, on_tick=_gcs_heartbeat)
    sim.step(15.0)
    assert sim.ap.nav_state.name == "AUTO_LOITER"
    assert "Connection to ground station lost" in sim.texts()


def test_inject_failure_denied_unless_sys_failure_en(sim) -> None:
    sim.hover(3.0)
    assert sim.command(M.MAV_CMD_INJECT_FAILURE, 101, 1, 0).result == DENIED
    assert sim.target.motors_on[0]
    sim.send(M.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1.4e-45,
                                         M.MAV_PARAM_TYPE_INT32))  # int 1, byte-wise
    assert sim.ap.params["SYS_FAILURE_EN"] == 1
    assert sim.command(M.MAV_CMD_INJECT_FAILURE, 101, 1, 0).result == ACCEPTED
    sim.step(0.05)
    assert not sim.target.motors_on[0]
    sim.step(3.0)
    assert sim.pos_ned[2] == 0.0  # fell to the ground
    assert sim.of_type("EXTENDED_SYS_STATE")[-1].landed_state == 1
    assert sim.command(M.MAV_CMD_INJECT_FAILURE, 7, 1, 0).result == UNSUPPORTED
    assert sim.command(M.MAV_CMD_INJECT_FAILURE, 101, 2, 0).result == UNSUPPORTED  # stuck


def test_inject_failure_battery_and_mavlink_signal(make_sim) -> None:
    sim = make_sim(params={"SYS_FAILURE_EN": 1})
    sim.step(0.5)
    assert sim.command(M.MAV_CMD_INJECT_FAILURE, 100, 1, 0).result == ACCEPTED
    assert sim.ap.battery.remaining == 0.0
    sim.step(0.5)
    assert sim.of_type("SYS_STATUS")[-1].battery_remaining == 0
    assert sim.command(M.MAV_CMD_INJECT_FAILURE, 100, 0, 0).result == ACCEPTED
    assert sim.ap.battery.remaining == pytest.approx(1.0, abs=0.01)
    ack = sim.command(M.MAV_CMD_INJECT_FAILURE, 105, 1, 0)
    assert ack.result == ACCEPTED and not sim.ap.link_silent  # the ACK still goes out
    sim.step(0.02)
    assert sim.ap.link_silent
    sim.command(M.MAV_CMD_INJECT_FAILURE, 105, 0, 0)
    sim.step(0.02)
    assert not sim.ap.link_silent


def test_scheduled_failures(sim) -> None:
    sim.hover(3.0)
    sim.ap.inject(Failure(FailureKind.LINK_LOSS, 0.3), sim.now)
    sim.ap.inject(Failure(FailureKind.LINK_DELAY, 0.25), sim.now)
    assert (sim.ap.link_loss_fraction, sim.ap.link_delay_s) == (0.3, 0.25)
    sim.ap.inject(Failure(FailureKind.LINK_CUT), sim.now)
    assert sim.ap.link_silent
    sim.ap.inject(Failure(FailureKind.LINK_OK), sim.now)
    assert not sim.ap.link_silent and sim.ap.link_loss_fraction == 0.0
    sim.ap.inject(Failure(FailureKind.KILL), sim.now)
    assert sim.step(0.5) == []  # silent
    assert sim.ap.link_silent and not sim.target.motors_on[0]
    sim.step(2.0)
    assert sim.pos_ned[2] == 0.0
    assert sim.send(M.MAVLink_ping_message(1, 1, 0, 0)) == []


