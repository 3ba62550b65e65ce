"""The flight-dynamics interface shared by every backend, plus wind and sensor-noise models.

A backend integrates N quadrotors at a fixed physics rate. ``step(cmd, dt_s)`` advances by
``dt_s``, which must be a whole number of physics steps (the controller rate divides the
physics rate, checked as PyFlyt does). Rotor commands are (N,4) thrusts [N] in the rotor order
of ``sim_bridge.flight.mixer`` (PX4 quad X: front-right CCW, rear-left CCW, front-left CW,
rear-right CW).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from sim_bridge.flight.params import VehicleParams
from sim_bridge.flight.rotation import quat_exp_rate, quat_multiply, quat_normalize
from sim_bridge.flight.types import BoolArray, FleetState, FloatArray


class RateError(ValueError):
    """Physics and control rates that do not fit together."""


@runtime_checkable
class FlightDynamics(Protocol):
    """N quadrotors integrated at ``physics_rate_hz``; ``state`` is the current FleetState."""

    n: int
    params: VehicleParams
    physics_rate_hz: float
    ground_z_m: float
    state: FleetState

    def step(self, rotor_thrust_cmd_n: FloatArray, dt_s: float) -> None:
        """Advance by dt_s (a whole number of physics steps) holding (N,4) rotor commands [N]."""
        ...

    def set_motors_enabled(self, mask: BoolArray) -> None:
        """(N,) False stops a vehicle's rotors (killed vehicles fall); True re-enables them."""
        ...

    def set_wind(
        self,
        mean_enu_m_s: FloatArray,
        gust_std_m_s: float = 0.0,
        gust_time_constant_s: float = 2.0,
    ) -> None:
        """Constant wind (3,) or (N,3) [m/s, ENU, the direction the air moves to] plus gusts."""
        ...


def validate_rates(physics_rate_hz: float, control_rate_hz: float | None = None) -> None:
    """Raise RateError unless the rates are positive and physics is a whole multiple of control."""
    if not math.isfinite(physics_rate_hz) or physics_rate_hz <= 0:
        raise RateError(f"physics_rate_hz must be positive, got {physics_rate_hz}")
    if control_rate_hz is None:
        return
    if not math.isfinite(control_rate_hz) or control_rate_hz <= 0:
        raise RateError(f"control_rate_hz must be positive, got {control_rate_hz}")
    ratio = physics_rate_hz / control_rate_hz
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
        raise RateError(
            f"physics_rate_hz ({physics_rate_hz}) must be an integer multiple of "
            f"control_rate_hz ({control_rate_hz})"
        )


def substeps_for(dt_s: float, physics_rate_hz: float) -> int:
    """Number of physics steps in dt_s; RateError if dt_s is not a whole number of them."""
    k = dt_s * physics_rate_hz
    steps = round(k)
    if steps < 1 or abs(k - steps) > 1e-6:
        raise RateError(
            f"dt_s={dt_s} is not a whole number of physics steps at {physics_rate_hz} Hz"
        )
    return int(steps)


class WindModel:
    """Mean wind plus first-order Gauss-Markov gusts per vehicle (ENU, m/s).

    Gusts follow g[k+1] = a g[k] + std sqrt(1 - a^2) w[k], a = exp(-dt/tau), w ~ N(0, I) from
    the injected generator, so their stationary standard deviation is ``gust_std_m_s``.
    """

    def __init__(self, n: int, rng: np.random.Generator) -> None:
        self._rng = rng
        self.mean_enu_m_s = np.zeros((n, 3))
        self.gust_enu_m_s = np.zeros((n, 3))
        self.gust_std_m_s = 0.0
        self.gust_time_constant_s = 2.0
        self._active = False

    def configure(
        self, mean_enu_m_s: FloatArray, gust_std_m_s: float, gust_time_constant_s: float
    ) -> None:
        """Set the mean wind (3,) or (N,3) [m/s] and the gust statistics."""
        if gust_std_m_s < 0 or gust_time_constant_s <= 0:
            raise ValueError("gust_std_m_s must be >= 0 and gust_time_constant_s > 0")
        self.mean_enu_m_s = np.broadcast_to(
            np.asarray(mean_enu_m_s, dtype=float), self.mean_enu_m_s.shape
        ).copy()
        self.gust_std_m_s = float(gust_std_m_s)
        self.gust_time_constant_s = float(gust_time_constant_s)
        if gust_std_m_s == 0.0:
            self.gust_enu_m_s[:] = 0.0
        self._active = self.gust_std_m_s > 0.0 or bool(np.any(self.mean_enu_m_s))

    @property
    def active(self) -> bool:
        """True if there is any wind at all (as of the last ``configure``)."""
        return self._active

    def advance(self, dt_s: float) -> FloatArray:
        """Step the gusts by dt_s and return the (N,3) wind velocity [m/s ENU]."""
        if self.gust_std_m_s > 0.0:
            a = math.exp(-dt_s / self.gust_time_constant_s)
            noise = self._rng.standard_normal(self.gust_enu_m_s.shape)
            self.gust_enu_m_s = a * self.gust_enu_m_s + (
                self.gust_std_m_s * math.sqrt(1.0 - a * a)
            ) * noise
        return self.mean_enu_m_s + self.gust_enu_m_s


@dataclass(frozen=True)
class SensorNoise:
    """White measurement noise standard deviations applied by ``measure_state``."""

    pos_m: float = 0.0
    vel_m_s: float = 0.0
    attitude_rad: float = 0.0
    rate_rad_s: float = 0.0


def measure_state(state: FleetState, noise: SensorNoise, rng: np.random.Generator) -> FleetState:
    """A noisy copy of ``state`` (what an estimator would report); the truth is unchanged."""
    n = len(state.pos_enu_m)
    small_rot = rng.standard_normal((n, 3)) * noise.attitude_rad
    quat = quat_normalize(quat_multiply(state.quat_wxyz, quat_exp_rate(small_rot, 1.0)))
    return FleetState(
        pos_enu_m=state.pos_enu_m + rng.standard_normal((n, 3)) * noise.pos_m,
        vel_enu_m_s=state.vel_enu_m_s + rng.standard_normal((n, 3)) * noise.vel_m_s,
        quat_wxyz=quat,
        omega_body_rad_s=state.omega_body_rad_s + rng.standard_normal((n, 3)) * noise.rate_rad_s,
        rotor_thrust_n=state.rotor_thrust_n.copy(),
        on_ground=state.on_ground.copy(),
    )
