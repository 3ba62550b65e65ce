"""EKF-like position estimate error: seeded random walks added to the true position.

PX4's local position is EKF2's estimate (GPS and baro noise through the filter), and PX4 controls
that estimate to the setpoint, so the estimate looks steady while the vehicle itself wanders
by the estimate's slow error. The stand-in reproduces this: the autopilot reports
``truth + error`` and shifts its position targets by the error's slow part.

Each component is an Ornstein-Uhlenbeck process (a random walk pulled back to 0 with time
constant tau, stationary standard deviation sigma), stepped with the exact discretisation, so
the statistics do not depend on the step, and seen through a 0.3 s low-pass (EKF2's output
is a filter state, smooth at the telemetry rate). Figures, PX4 v1.16 SIH: LOCAL_POSITION_NED
altitude rms 0.06 m, within +-0.2 m (reference, section 11; 0.09-0.17 m and +-0.22-0.29 m in
three 15 s hovers on a machine at load 9); horizontal 0.26-0.58 m from its mean in those
hovers; a slow altitude error of a few tenths of a metre (at rest 0.04-0.25 m, after landing
up to 0.6 m), which is why GLOBAL_POSITION_INT.relative_alt (above home, the estimate at
arming) reads 0.16-0.31 m off -z. The body's slow offset from its estimate cannot be seen over
MAVLink; it is kept at 0.2 m (the issue's lanes wandering 1-1.5 m sideways are the closed
loop's, not the estimate's alone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NoiseSpec:
    """Standard deviations (m) and time constants (s) of the estimate error components."""

    horizontal_slow_m: float = 0.2
    horizontal_slow_tau_s: float = 20.0
    horizontal_fast_m: float = 0.05
    horizontal_fast_tau_s: float = 2.0
    vertical_m: float = 0.07
    vertical_tau_s: float = 1.0
    vertical_slow_m: float = 0.3
    vertical_slow_tau_s: float = 30.0


#: No error at all (an ideal estimator).
NO_NOISE = NoiseSpec(0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0)


#: Time constant (s) of the first-order smoothing of every component: EKF2's output is a filter
#: state, smooth at the telemetry rate, not white jitter (a jittery position differentiated at
#: 50 Hz would read as metres per second of velocity noise).
SMOOTH_TAU_S = 0.3


class _OU:
    """One Ornstein-Uhlenbeck component of ``dim`` axes, started from its stationary law, seen
    through a first-order low-pass (``value``, a list of ``dim`` floats). Its draws come from
    `EstimateError.step` (one draw for every component: the same stream, fewer calls)."""

    def __init__(self, sigma: float, tau_s: float, dim: int, rng: np.random.Generator) -> None:
        self.sigma = sigma
        self.tau_s = tau_s
        self.dim = dim
        start = rng.normal(0.0, 1.0, dim) * sigma if sigma > 0.0 else np.zeros(dim)
        self._raw: list[float] = start.tolist()
        self.value: list[float] = list(self._raw)
        self._coeffs_dt_s = math.nan
        self._coeffs = (0.0, 0.0, 0.0, 0.0)

    @property
    def active(self) -> bool:
        """It moves (and draws noise) at all."""
        return self.sigma > 0.0

    def step(self, dt_s: float, noise: list[float], at: int) -> None:
        """Advance by dt_s > 0 with standard normal draws ``noise[at:at + dim]``."""
        if dt_s != self._coeffs_dt_s:  # the autopilot's period: computed once
            a = math.exp(-dt_s / self.tau_s)
            b = math.exp(-dt_s / SMOOTH_TAU_S)
            self._coeffs = (a, self.sigma * math.sqrt(1.0 - a * a), b, 1.0 - b)
            self._coeffs_dt_s = dt_s
        a, c, b, b1 = self._coeffs
        raw, value = self._raw, self.value
        for k in range(self.dim):
            r = a * raw[k] + c * noise[at + k]
            raw[k] = r
            value[k] = b * value[k] + b1 * r


class EstimateError:
    """The estimate error of one vehicle, ``ned_m`` (N, E, D metres), and its slow part
    ``slow_ned_m``: the part the position controller follows (the fast part is faster than
    PX4's position loop, so it shows in the telemetry and barely moves the vehicle)."""

    def __init__(self, rng: np.random.Generator, spec: NoiseSpec = NoiseSpec()) -> None:
        self.spec = spec
        self.rng = rng
        self._h_slow = _OU(spec.horizontal_slow_m, spec.horizontal_slow_tau_s, 2, rng)
        self._h_fast = _OU(spec.horizontal_fast_m, spec.horizontal_fast_tau_s, 2, rng)
        self._v = _OU(spec.vertical_m, spec.vertical_tau_s, 1, rng)
        self._v_slow = _OU(spec.vertical_slow_m, spec.vertical_slow_tau_s, 1, rng)
        self._moving = [c for c in (self._h_slow, self._h_fast, self._v, self._v_slow)
                        if c.active]
        self._draws = sum(c.dim for c in self._moving)
        self.ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.slow_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._refresh()

    def _refresh(self) -> None:
        hs, vs = self._h_slow.value, self._v_slow.value
        self.slow_ned_m = (hs[0], hs[1], vs[0])
        hf = self._h_fast.value
        self.ned_m = (hs[0] + hf[0], hs[1] + hf[1], self._v.value[0] + vs[0])

    def step(self, dt_s: float) -> None:
        """Advance every component by ``dt_s`` seconds (one draw of standard normals for all,
        in the components' order: the stream their own draws would take)."""
        if dt_s <= 0.0 or not self._moving:
            return
        noise = self.rng.standard_normal(self._draws).tolist()
        at = 0
        for c in self._moving:
            c.step(dt_s, noise, at)
            at += c.dim
        self._refresh()
