"""The paper's sliding-mode position tracking law (eq. 42-45), with the sign slip fixed.

With e_p = p - c, e_v = v - c' (eq. 42-43) and the sliding variable (eq. 44)

    sigma = e_v + L1 tanh(mu1 e_p),

its derivative along the translational dynamics v' = -g e3 + f / m (f the thrust force) is

    sigma' = (f / m - g e3 - c'') + L1 mu1 sech^2(mu1 e_p) ⊙ e_v.

Choosing the force (eq. 45 corrected: the printed "+ L2 tanh" would drive sigma away from 0)

    f / m = g e3 + c'' - L1 mu1 sech^2(mu1 e_p) ⊙ e_v - L2 tanh(mu2 sigma) + a_extra

gives, with a_extra = 0, sigma' = -L2 tanh(mu2 sigma) per axis. V = sigma^T sigma / 2 then has
V' = -sigma^T L2 tanh(mu2 sigma) < 0 for sigma != 0, so sigma -> 0 (at rate >= L2 mu2 once
|mu2 sigma| is small). On sigma = 0, e_p' = -L1 tanh(mu1 e_p), so e_p -> 0 with |e_v| bounded by
lambda_max(L1): the velocity bound the paper mentions. ``a_extra`` is eq. 45's repulsion term
(the coordinator's business: pass it as ``extra_acc_enu_m_s2``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim_bridge.flight.types import FloatArray


@dataclass(frozen=True)
class SlidingModeGains:
    """Gains of eq. 44-45; defaults are the paper's section 8.3 values (ENU x, y, z axes)."""

    l1: FloatArray = field(default_factory=lambda: np.array([2.0, 2.5, 3.0]))
    l2: FloatArray = field(default_factory=lambda: np.array([2.5, 3.0, 4.0]))
    mu1: float = 2.0
    mu2: float = 1.5

    def __post_init__(self) -> None:
        for name in ("l1", "l2"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (3,) or np.any(~np.isfinite(arr)) or np.any(arr <= 0):
                raise ValueError(f"SlidingModeGains.{name}: expected 3 positive numbers")
            object.__setattr__(self, name, arr)
        if not (self.mu1 > 0 and self.mu2 > 0):
            raise ValueError("SlidingModeGains.mu1 and mu2 must be positive")


def sliding_surface(
    pos_err_m: FloatArray, vel_err_m_s: FloatArray, gains: SlidingModeGains
) -> FloatArray:
    """Eq. 44: sigma = e_v + L1 tanh(mu1 e_p), (N,3) [m/s]."""
    return vel_err_m_s + gains.l1 * np.tanh(gains.mu1 * pos_err_m)


def sliding_mode_accel(
    pos_err_m: FloatArray,
    vel_err_m_s: FloatArray,
    target_acc_enu_m_s2: FloatArray,
    gains: SlidingModeGains,
) -> FloatArray:
    """Corrected eq. 45 without gravity: the (N,3) ENU acceleration setpoint [m/s^2] the thrust
    must add to gravity compensation (f / m = g e3 + returned value).

    pos_err_m = p - c, vel_err_m_s = v - c', target_acc_enu_m_s2 = c'' (zeros if unknown).
    """
    th = np.tanh(gains.mu1 * pos_err_m)
    sigma = vel_err_m_s + gains.l1 * th
    surface_rate = gains.l1 * gains.mu1 * (1.0 - th * th) * vel_err_m_s
    return target_acc_enu_m_s2 - surface_rate - gains.l2 * np.tanh(gains.mu2 * sigma)
