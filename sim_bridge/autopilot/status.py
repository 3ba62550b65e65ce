"""The vehicle status the autopilot core maintains and the telemetry layer reads (no logic here)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.autopilot.battery import Battery
from sim_bridge.autopilot.frames import Quat, Vec3
from sim_bridge.autopilot.modes import NavState

NAN = math.nan


@dataclass
class Home:
    """Home position: local NED (m), geodetic (deg, deg, m AMSL), heading (rad, NED)."""

    pos_ned_m: Vec3
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    yaw_ned_rad: float


@dataclass
class TrajectoryEcho:
    """The active position-control target, vehicle-local NED (for POSITION_TARGET_LOCAL_NED)."""

    pos_ned_m: Vec3 = (NAN, NAN, NAN)
    vel_ned_m_s: Vec3 = (NAN, NAN, NAN)
    acc_ned_m_s2: Vec3 = (NAN, NAN, NAN)
    yaw_ned_rad: float = NAN
    yaw_rate_rad_s: float = NAN


@dataclass
class AttitudeEcho:
    """The active offboard attitude target (for ATTITUDE_TARGET), FRD -> NED."""

    q_ned_frd: Quat = (1.0, 0.0, 0.0, 0.0)
    rates_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)
    thrust_norm: float = 0.0
    type_mask: int = 0


@dataclass
class VehicleStatus:
    """Snapshot of one vehicle as MAVLink reports it (refreshed by ``Autopilot.update``)."""

    system_id: int
    boot_s: float
    battery: Battery
    pos_ned_m: Vec3 = (0.0, 0.0, 0.0)
    vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    q_ned_frd: Quat = (1.0, 0.0, 0.0, 0.0)
    rates_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)
    euler_rad: Vec3 = (0.0, 0.0, 0.0)
    armed: bool = False
    nav_state: NavState = NavState.AUTO_LOITER
    system_status: int = 3
    landed_state: int = 1
    ekf_valid: bool = False
    armable: bool = False
    home: Home | None = None
    trajectory: TrajectoryEcho | None = None
    attitude_target: AttitudeEcho | None = None
