"""The attitude setpoint form: the section-8 tracking law (`gcs_swarm.coverage.tracking`) run
in the coordinator at its own rate (>= 50 Hz) on the latest centroids of the partition (which
may run slower, at ``control.rate_hz``), through the safety layer, to per-vehicle attitude and
normalised collective thrust (pure; mission frame ENU/FLU; no I/O, no clock).

Between two partitions each centroid is carried along by F(t)'s velocity there, so the target
moves smoothly at the attitude rate. A vehicle outside the partition (before JOIN, dropped)
tracks a fixed hold point with zero feed-forward.

Mass and maximum thrust are not on MAVLink: `ThrustModel` holds them, with the built-in
simulator's X500 as the default; the hover thrust fraction is the tuning anchor:
thrust_norm = hover_thrust_norm x T / (m g), so only that fraction matters. A vehicle whose
autopilot reported its own (PX4's MPC_THR_HOVER, read by its lifecycle) uses that one; the
heading is the one the mission commands (`ControlLoop.yaw_enu_rad`), as in the other forms.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.coverage.motion import RegionMotion, acceleration_of
from gcs_swarm.coverage.tracking import (
    GRAVITY_M_S2,
    TrackingLaw,
    collective_thrust,
    flat_attitude,
    limit_tilt,
    reference_velocity,
    tracking_accel,
)
from gcs_swarm.mission.domain import Mission
from gcs_swarm.safety import SafetyLayer

FloatArray = NDArray[np.float64]

#: The attitude loop's nominal rate, Hz of mission time. Section 8 needs >= 50 Hz; the
#: margin absorbs the ticks a loaded machine makes the coordinator skip (never burst).
ATTITUDE_RATE_HZ = 60.0
#: Largest tilt of the thrust axis from vertical (PX4 MPC_TILTMAX_AIR is 45 deg).
MAX_TILT_RAD = math.radians(35.0)
#: Smallest vertical thrust per unit mass, m/s^2 (never command a free fall).
MIN_UP_ACCEL_M_S2 = 0.3 * GRAVITY_M_S2
class VehicleTuning(Protocol):
    """What the attitude form needs to know of one vehicle (its `VehicleLifecycle`)."""

    @property
    def hover_thrust_norm(self) -> float | None:
        """The vehicle's own hover thrust fraction, None: the model's."""
        ...


@dataclass(frozen=True)
class ThrustModel:
    """Mass (kg) and hover thrust fraction (0..1 of the maximum collective thrust)."""

    mass_kg: float
    hover_thrust_norm: float

    def __post_init__(self) -> None:
        if not (self.mass_kg > 0 and 0 < self.hover_thrust_norm < 1):
            raise ValueError("ThrustModel: mass > 0 and 0 < hover_thrust_norm < 1 required")

    @property
    def max_thrust_n(self) -> float:
        """Maximum collective thrust, N."""
        return self.mass_kg * GRAVITY_M_S2 / self.hover_thrust_norm

    def thrust_norm(self, thrust_n: FloatArray,
                    hover_thrust_norm: FloatArray | None = None) -> FloatArray:
        """Collective thrust (N) as SET_ATTITUDE_TARGET's 0..1; ``hover_thrust_norm``: each
        row's own hover fraction (default: the model's)."""
        if hover_thrust_norm is None:
            return np.asarray(np.clip(thrust_n / self.max_thrust_n, 0.0, 1.0))
        max_thrust_n = self.mass_kg * GRAVITY_M_S2 / hover_thrust_norm
        return np.asarray(np.clip(thrust_n / max_thrust_n, 0.0, 1.0))


#: The built-in simulator's Holybro X500 (copied from sim_bridge/flight/x500.yaml, which this
#: package must not import): mass_kg 2.064, rotor_thrust_max_n 8.55 x 4 rotors = 34.2 N, so
#: it hovers at 2.064 x 9.80665 / 34.2 = 0.592 of full thrust.
X500_THRUST = ThrustModel(mass_kg=2.064, hover_thrust_norm=2.064 * GRAVITY_M_S2 / (4 * 8.55))


@dataclass(frozen=True)
class AttitudeCommand:
    """One vehicle's output: attitude (3, 3) (body FLU axes in ENU) and thrust 0..1."""

    rot_enu_flu: FloatArray
    thrust_norm: float


class AttitudeTracker:
    """Latest centroids in, attitude and thrust per vehicle out (see module docstring)."""

    def __init__(self, mission: Mission, motion: RegionMotion, safety: SafetyLayer,
                 model: ThrustModel = X500_THRUST, *,
                 tuning: Callable[[int], VehicleTuning | None] | None = None,
                 yaw_enu_rad: Callable[[], float] = lambda: math.pi / 2) -> None:
        """``tuning(sys_id)``: that vehicle's hover thrust (None, or no ``tuning``: the
        model's); ``yaw_enu_rad()``: the heading commanded (eq. 49's psi_ref, mission ENU
        rad; default north)."""
        tr = mission.control.tracking
        self.law = TrackingLaw.of(tr.l1_diag, tr.l2_diag, tr.lij_diag, tr.mu1, tr.mu2,
                                  mission.control.repulsion_distance_m)
        self.motion = motion
        self.safety = safety
        self.model = model
        self._tuning = tuning
        self._yaw_enu_rad = yaw_enu_rad
        self._targets: dict[int, FloatArray] = {}
        self._targets_t_s = 0.0
        self._held = False

    def set_targets(self, t_task_s: float, sys_ids: Sequence[int],
                    centroid_m: FloatArray, *, held: bool = False) -> None:
        """The partition's centroids (rows in ``sys_ids`` order) at task time ``t_task_s``;
        ``held``: F(t) stands still there (an operator pause), so do the targets."""
        self._targets = {sid: np.asarray(centroid_m[k], dtype=float)
                         for k, sid in enumerate(sys_ids)}
        self._targets_t_s = t_task_s
        self._held = held

    def has_target(self, sys_id: int) -> bool:
        """The vehicle is in the latest partition."""
        return sys_id in self._targets

    def _target_state(self, t_task_s: float, sys_ids: Sequence[int],
                      hold_m: dict[int, FloatArray]) -> tuple[FloatArray, ...]:
        """c, c', c'' for every row: carried centroids, or hold points at rest."""
        n = len(sys_ids)
        c, c_dot, c_ddot = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        tracked = [k for k, sid in enumerate(sys_ids) if sid in self._targets]
        for k, sid in enumerate(sys_ids):
            if sid not in self._targets:
                c[k] = hold_m[sid]
        if tracked and self._held:  # at rest on the held centroids
            c[tracked] = self.safety.clamp_position(
                np.array([self._targets[sys_ids[k]] for k in tracked]))
        elif tracked:
            base = np.array([self._targets[sys_ids[k]] for k in tracked])
            dt = max(0.0, t_task_s - self._targets_t_s)
            v0 = self.motion.velocity_of(self._targets_t_s, base)
            here = base + v0 * dt
            c[tracked] = self.safety.clamp_position(here)
            c_dot[tracked] = self.motion.velocity_of(t_task_s, here)
            c_ddot[tracked] = acceleration_of(self.motion, t_task_s, here)
        return c, c_dot, c_ddot

    def commands(self, t_task_s: float, sys_ids: Sequence[int], pos_m: FloatArray,
                 vel_m_s: FloatArray, rot_enu_flu: FloatArray,
                 hold_m: dict[int, FloatArray]) -> list[AttitudeCommand]:
        """Attitude and thrust for the vehicles ``sys_ids`` (rows of ``pos_m``, ``vel_m_s``
        (N, 3) and their current attitudes ``rot_enu_flu`` (N, 3, 3)); a vehicle outside the
        partition tracks ``hold_m[sys_id]``.

        The law's reference velocity v_ref = c' - L1 tanh(mu1 (p - c)) goes through the
        safety layer (separation, geofence, u_max) before the feedback uses it; the thrust
        vector is kept within MAX_TILT_RAD of vertical.
        """
        if not len(sys_ids):
            return []
        c, c_dot, c_ddot = self._target_state(t_task_s, sys_ids, hold_m)
        v_ref = reference_velocity(self.law, pos_m - c, c_dot)
        v_safe, _ = self.safety.apply(pos_m, v_ref)
        acc = tracking_accel(self.law, pos_m, vel_m_s, c, c_dot, c_ddot, ref_vel_m_s=v_safe)
        acc = limit_tilt(acc, MAX_TILT_RAD, MIN_UP_ACCEL_M_S2)
        force_n = self.model.mass_kg * acc  # eq. 45's a_des is a force
        hover = self._hover_thrust(sys_ids)
        rot_des = flat_attitude(force_n, self._yaw_enu_rad())
        thrust = self.model.thrust_norm(collective_thrust(force_n, rot_enu_flu), hover)
        return [AttitudeCommand(rot_des[k], float(thrust[k])) for k in range(len(sys_ids))]

    def _hover_thrust(self, sys_ids: Sequence[int]) -> FloatArray | None:
        """Per row: the vehicle's hover thrust fraction (None: the model's for every row)."""
        if self._tuning is None:
            return None
        hover = np.full(len(sys_ids), self.model.hover_thrust_norm)
        for k, sid in enumerate(sys_ids):
            t = self._tuning(sid)
            if t is not None and t.hover_thrust_norm is not None:
                hover[k] = t.hover_thrust_norm
        return hover
