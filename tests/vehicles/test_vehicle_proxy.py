"""VehicleProxy state from telemetry, stepping an explicit now_s."""

from __future__ import annotations

import numpy as np
import pytest
from vehicle_wire import (
    gps_origin,
    heartbeat,
    home_position,
    local_position,
    px4_metres_per_metre,
    wire,
)

from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mission.domain import Origin
from gcs_swarm.vehicles.autopilots import FlightMode, PX4Strategy
from gcs_swarm.vehicles.frames import VehicleFrame
from gcs_swarm.vehicles.proxy import FrameStack, VehicleProxy, refresh_enu

MISSION = Origin(47.397742, 8.545594, 488.0)
HOLD, OFFBOARD = 50593792, 393216


def _proxy(sys_id: int = 1) -> VehicleProxy:
    return VehicleProxy(sys_id, PX4Strategy(), MISSION)


def test_two_vehicles_report_the_same_mission_point_from_different_local_ned() -> None:
    origins = {1: Origin(47.397742, 8.545994, 488.5), 2: Origin(47.398012, 8.545594, 487.2)}
    target = np.array([12.0, -7.0, 3.0])
    for sys_id, origin in origins.items():
        p = _proxy(sys_id)
        p.handle(gps_origin(sys_id, origin.lat_deg, origin.lon_deg, origin.alt_m), 0.0)
        # what the vehicle would report being at the mission point (its own NED)
        ned = VehicleFrame.between(p.origin, MISSION).pos_ned_from_enu(target)
        p.handle(local_position(sys_id, ned, (1.0, 2.0, -0.5)), 0.1)
        assert p.origin_source == "GPS_GLOBAL_ORIGIN"
        assert np.allclose(p.pos_enu_m, target, atol=1e-3)
        north, east = px4_metres_per_metre(origin.lat_deg, origin.alt_m)  # PX4's local metres
        # (the vehicle's and the mission's tangent planes, 30 m apart, are rotated 5e-6 rad)
        assert p.vel_enu_m_s == pytest.approx([2.0 / east, 1.0 / north, 0.5], abs=1e-4)


def test_home_position_gives_the_origin_until_gps_global_origin_arrives() -> None:
    p = _proxy()
    p.handle(local_position(1, (1.0, 2.0, -3.0)), 0.0)
    assert p.pos_enu_m is None  # no origin yet
    p.handle(home_position(1, MISSION.lat_deg, MISSION.lon_deg, MISSION.alt_m, (0.5, 0.0, 0.0)),
             0.1)
    assert p.origin_source == "HOME_POSITION"
    # home is 0.5 m north of the origin, and home is the mission origin: origin at -0.5 m N
    assert p.pos_enu_m == pytest.approx([2.0, 0.5, 3.0], abs=0.01)
    assert p.home_enu_m == pytest.approx([0.0, 0.0, 0.0], abs=0.01)
    p.handle(gps_origin(1, MISSION.lat_deg, MISSION.lon_deg, MISSION.alt_m), 0.2)
    assert p.origin_source == "GPS_GLOBAL_ORIGIN"
    assert p.pos_enu_m == pytest.approx([2.0, 1.0, 3.0], abs=0.01)


def test_heartbeat_mode_armed_failsafe_and_link_loss() -> None:
    p = _proxy()
    assert p.is_lost(0.0) and not p.connected
    p.handle(heartbeat(1, HOLD), 10.0)
    assert p.mode is FlightMode.HOLD and not p.armed and not p.failsafe
    p.handle(heartbeat(1, OFFBOARD, armed=True, status=4), 11.0)
    assert p.mode is FlightMode.OFFBOARD and p.armed and p.in_setpoint_mode
    p.handle(heartbeat(1, 84148224, armed=True, status=5), 12.0)  # RTL failsafe, CRITICAL
    assert p.mode is FlightMode.RTL and p.failsafe and not p.in_setpoint_mode
    assert p.link_age_s(14.5) == pytest.approx(2.5)
    assert not p.is_lost(15.0)
    assert p.is_lost(15.01)
    assert not p.is_lost(15.01, timeout_s=5.0)
    # a GCS heartbeat, another component or another system id does not count as the vehicle
    p.handle(heartbeat(1, OFFBOARD, comp_id=190, mav_type=6), 20.0)
    p.handle(heartbeat(1, OFFBOARD, comp_id=2), 20.0)
    p.handle(heartbeat(2, OFFBOARD), 20.0)
    assert p.is_lost(20.0) and p.mode is FlightMode.RTL


def test_sys_status_health_battery_and_landed_state() -> None:
    p = _proxy()
    present, health = 0x0200402F, 0x1320C83F  # PX4 v1.16 SIH values
    p.handle(wire(mavlink2.MAVLink_sys_status_message(
        present, present, health, 500, 16200, -100, 87, 0, 0, 0, 0, 0, 0), 1), 0.0)
    assert p.gps_ok and p.armable
    assert p.battery.remaining_pct == 87.0 and p.battery.voltage_v == pytest.approx(16.2)
    p.handle(wire(mavlink2.MAVLink_sys_status_message(
        present, present, health & ~0x20 & ~0x10000000, 500, 16200, -100, 12, 0, 0, 0, 0, 0, 0),
        1), 1.0)
    assert not p.gps_ok and not p.armable and p.battery.remaining_pct == 12.0
    p.handle(wire(mavlink2.MAVLink_extended_sys_state_message(0, 2), 1), 2.0)
    assert p.in_air
    p.handle(wire(mavlink2.MAVLink_extended_sys_state_message(0, 1), 1), 3.0)
    assert not p.in_air
    p.handle(wire(mavlink2.MAVLink_attitude_message(0, 0.1, -0.2, 1.5, 0.0, 0.0, 0.3), 1), 3.0)
    assert p.attitude is not None and p.attitude.yaw_rad == pytest.approx(1.5)


def test_fleet_wide_batch_conversion_gives_each_vehicles_own_mission_frame_position() -> None:
    """refresh_enu converts many vehicles at once through each one's own origin: the same
    mission-frame positions and velocities as one by one, and a new position replaces it."""
    rng = np.random.default_rng(5)
    batch, single = [], []
    for k in range(12):
        origin = Origin(MISSION.lat_deg + 1e-4 * k, MISSION.lon_deg - 2e-4 * k, 480.0 + k)
        ned, vel = rng.uniform(-50, 50, 3), rng.uniform(-3, 3, 3)
        for group in (batch, single):
            p = _proxy(k + 1)
            p.handle(gps_origin(k + 1, origin.lat_deg, origin.lon_deg, origin.alt_m), 0.0)
            p.handle(local_position(k + 1, ned, vel), 0.1)
            group.append(p)
    no_frame = VehicleProxy(99, PX4Strategy(), None)
    no_frame.handle(local_position(99, (1.0, 2.0, 3.0)), 0.1)
    refresh_enu([*batch, no_frame])
    assert no_frame.pos_enu_m is None and no_frame.vel_enu_m_s is None
    for a, b in zip(batch, single, strict=True):
        assert a._pos_enu_cache is not None  # filled by the batch, not on this read
        np.testing.assert_allclose(a.pos_enu_m, b.pos_enu_m, atol=1e-9)
        np.testing.assert_allclose(a.vel_enu_m_s, b.vel_enu_m_s, atol=1e-12)
        with pytest.raises(ValueError):
            a.pos_enu_m[0] = 0.0  # shared by every reader of the tick: read-only
    p = batch[3]
    target = np.array([4.0, -6.0, 8.0])
    p.handle(local_position(4, p.frame.pos_ned_from_enu(target), (0.0, 1.0, 0.0)), 0.2)
    refresh_enu(batch)
    np.testing.assert_allclose(p.pos_enu_m, target, atol=1e-5)  # float32 on the wire
    np.testing.assert_allclose(p.vel_ned_m_s, [0.0, 1.0, 0.0])


def test_batch_conversion_with_a_kept_frame_stack_follows_a_vehicle_whose_origin_moves() -> None:
    """The stacked frames are reused from tick to tick; a vehicle that reports a new
    GPS_GLOBAL_ORIGIN (an EKF reset) gets a new frame, and the next batch must use it, for
    every vehicle or only the ones with a new position."""
    stack = FrameStack()
    fleet = []
    for k in range(8):
        p = _proxy(k + 1)
        p.handle(gps_origin(k + 1, MISSION.lat_deg, MISSION.lon_deg + 1e-4 * k, 488.0), 0.0)
        p.handle(local_position(k + 1, (1.0, 2.0, -3.0)), 0.1)
        fleet.append(p)
    refresh_enu(fleet, stack)
    moved = fleet[2]
    before = moved.pos_enu_m.copy()
    moved.handle(gps_origin(3, MISSION.lat_deg + 1e-4, MISSION.lon_deg + 2e-4, 490.0), 0.2)
    for p in fleet[:6]:  # new positions for some vehicles only: the batch takes a subset
        p.handle(local_position(p.system_id, (1.0, 2.0, -3.0)), 0.3)
    refresh_enu(fleet, stack)
    assert moved._pos_enu_cache is not None
    np.testing.assert_allclose(moved.pos_enu_m, moved.frame.pos_enu_from_ned([1.0, 2.0, -3.0]),
                               atol=1e-9)
    # 1e-4 deg of latitude is ~11 m north and the origin 2 m higher: the position moved too
    assert moved.pos_enu_m[1] - before[1] == pytest.approx(11.1, abs=0.2)
    assert moved.pos_enu_m[2] - before[2] == pytest.approx(2.0, abs=0.01)
    for p in fleet:
        np.testing.assert_allclose(p.pos_enu_m, p.frame.pos_enu_from_ned([1.0, 2.0, -3.0]),
                                   atol=1e-9)
