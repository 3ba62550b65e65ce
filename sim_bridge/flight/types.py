"""Array types shared by the flight dynamics, the flight controller and the autopilot core.

Frames: the simulator's world frame is ENU (x east, y north, z up, metres, origin at the
simulator origin); bodies are FLU (x forward, y left, z up), so thrust acts along R @ e3 with
e3 = [0, 0, 1] (eq. 39, with the paper's slip corrected). Quaternions are scalar-first
``quat_wxyz`` and rotate body vectors into the world frame. Every array has N rows, one per
vehicle. Conversion to MAVLink's NED/FRD happens only in the autopilot's message layer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


#: Heading of a vehicle at spawn: north (ENU yaw pi/2), as PX4 v1.16 SIH spawns (measured 0.3
#: and -0.4 deg from north on ../shared/px4-sitl).
SPAWN_YAW_ENU_RAD = float(np.pi / 2.0)


@dataclass
class FleetState:
    """Rigid-body state of N vehicles (mutable, owned by a flight-dynamics backend).

    pos_enu_m (N,3), vel_enu_m_s (N,3), quat_wxyz (N,4) body->world,
    omega_body_rad_s (N,3) FLU body rates, rotor_thrust_n (N,4) current (lagged) rotor thrusts,
    on_ground (N,) bool: resting on the ground plane z = ground_z_m.
    """

    pos_enu_m: FloatArray
    vel_enu_m_s: FloatArray
    quat_wxyz: FloatArray
    omega_body_rad_s: FloatArray
    rotor_thrust_n: FloatArray
    on_ground: BoolArray

    @classmethod
    def at_rest(cls, pos_enu_m: FloatArray, yaw_enu_rad: float = SPAWN_YAW_ENU_RAD) -> FleetState:
        """N vehicles resting level at the given positions, motors stopped, nose at
        ``yaw_enu_rad`` (ENU: 0 east, pi/2 north; default north, as PX4 SIH spawns)."""
        n = len(pos_enu_m)
        quat = np.zeros((n, 4))
        quat[:, 0] = np.cos(yaw_enu_rad / 2.0)
        quat[:, 3] = np.sin(yaw_enu_rad / 2.0)
        return cls(
            pos_enu_m=np.array(pos_enu_m, dtype=float),
            vel_enu_m_s=np.zeros((n, 3)),
            quat_wxyz=quat,
            omega_body_rad_s=np.zeros((n, 3)),
            rotor_thrust_n=np.zeros((n, 4)),
            on_ground=np.ones(n, dtype=bool),
        )


@dataclass
class ControlTarget:
    """What the autopilot asks the flight controller for, per vehicle (PX4 trajectory_setpoint).

    NaN in any field means "not requested" (PX4's convention); the controller picks the
    innermost requested level per vehicle:

    - ``attitude_quat_wxyz`` (N,4) and ``thrust_norm`` (N,) [0..1] or ``body_rate_rad_s`` (N,3):
      attitude/rate control (SET_ATTITUDE_TARGET);
    - otherwise position / velocity / acceleration per axis in the world ENU frame
      (``pos_enu_m``, ``vel_enu_m_s`` as feed-forward when a position is also given,
      ``acc_enu_m_s2``), with ``yaw_enu_rad`` (0 = east, counter-clockwise) or
      ``yaw_rate_rad_s``;
    - ``motors_on`` (N,) False = rotors stopped (disarmed or killed).

    ``use_sliding_mode`` (N,) selects the paper's eq. 42-45 law as the position controller.
    """

    n: int
    pos_enu_m: FloatArray = field(init=False)
    vel_enu_m_s: FloatArray = field(init=False)
    acc_enu_m_s2: FloatArray = field(init=False)
    yaw_enu_rad: FloatArray = field(init=False)
    yaw_rate_rad_s: FloatArray = field(init=False)
    attitude_quat_wxyz: FloatArray = field(init=False)
    body_rate_rad_s: FloatArray = field(init=False)
    thrust_norm: FloatArray = field(init=False)
    motors_on: BoolArray = field(init=False)
    use_sliding_mode: BoolArray = field(init=False)

    def __post_init__(self) -> None:
        n = self.n
        self.pos_enu_m = np.full((n, 3), np.nan)
        self.vel_enu_m_s = np.full((n, 3), np.nan)
        self.acc_enu_m_s2 = np.full((n, 3), np.nan)
        self.yaw_enu_rad = np.full(n, np.nan)
        self.yaw_rate_rad_s = np.full(n, np.nan)
        self.attitude_quat_wxyz = np.full((n, 4), np.nan)
        self.body_rate_rad_s = np.full((n, 3), np.nan)
        self.thrust_norm = np.full(n, np.nan)
        self.motors_on = np.zeros(n, dtype=bool)
        self.use_sliding_mode = np.zeros(n, dtype=bool)

    def clear(self, i: int) -> None:
        """Forget every setpoint of vehicle i (keeps motors_on and the controller choice)."""
        for arr in (
            self.pos_enu_m,
            self.vel_enu_m_s,
            self.acc_enu_m_s2,
            self.yaw_enu_rad,
            self.yaw_rate_rad_s,
            self.attitude_quat_wxyz,
            self.body_rate_rad_s,
            self.thrust_norm,
        ):
            arr[i] = np.nan
