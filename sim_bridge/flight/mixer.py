"""X-configuration rotor geometry, allocation matrix and a prioritising mixer.

Rotor order and spin directions follow PX4's quadrotor X (airframe 4001, x500), in body FLU:

====  ==========  =====================  ==========================
 i     position    (x, y) / (L / sqrt 2)  spin (seen from above)
====  ==========  =====================  ==========================
 0     front right  (+1, -1)              counter-clockwise (CCW)
 1     rear left    (-1, +1)              counter-clockwise (CCW)
 2     front left   (+1, +1)              clockwise (CW)
 3     rear right   (-1, -1)              clockwise (CW)
====  ==========  =====================  ==========================

Each rotor pushes along body +z with thrust t_i [N] and exerts a reaction (drag) torque
-s_i c t_i about body z on the airframe, s_i = +1 for CCW rotors, c = rotor_drag_torque_coeff_m.
"""

from __future__ import annotations

import numpy as np

from sim_bridge.flight.params import VehicleParams
from sim_bridge.flight.rotation import clamp
from sim_bridge.flight.types import BoolArray, FloatArray

# Unit rotor positions (x, y) in body FLU (scaled by arm_length / sqrt(2)) and spin signs.
ROTOR_XY_UNIT = np.array([[1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [-1.0, -1.0]])
ROTOR_SPIN_CCW = np.array([1.0, 1.0, -1.0, -1.0])


def allocation_matrix(params: VehicleParams) -> FloatArray:
    """(4,4) matrix A with [thrust_n, tau_x, tau_y, tau_z] (body FLU) = A @ rotor_thrust_n."""
    d = params.arm_length_m / np.sqrt(2.0)
    x = ROTOR_XY_UNIT[:, 0] * d
    y = ROTOR_XY_UNIT[:, 1] * d
    # tau = r x (0, 0, t) = (y t, -x t, 0); drag torque opposes the rotor's spin.
    return np.stack(
        (np.ones(4), y, -x, -ROTOR_SPIN_CCW * params.rotor_drag_torque_coeff_m), axis=0
    )


class XMixer:
    """Precomputed X mixer for one parameter set (see mix_x for the semantics)."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self.alloc = allocation_matrix(params)
        inv = np.linalg.inv(self.alloc)
        self._col_thrust = inv[:, 0].copy()  # = 1/4 each
        self._cols_rp = inv[:, 1:3].T.copy()  # (2,4)
        self._col_yaw = inv[:, 3].copy()
        self._cols_torque = inv[:, 1:].T.copy()  # (3,4)
        #: (3,4) rotor thrusts [N] per unit body torque [N m] of the plain inverse
        self.torque_columns = self._cols_torque
        self.rotor_max_n = params.rotor_thrust_max_n
        # Which body axes the last mix() could not deliver in full (roll, pitch, yaw), (N,3):
        # the rate controller stops integrating on them (PX4's saturation-based anti-windup).
        self.limited: BoolArray = np.zeros((0, 3), dtype=bool)
        #: False when the last mix() delivered every axis in full (limited is all False).
        self.any_limited = False
        self._none_limited: BoolArray = np.zeros((0, 3), dtype=bool)

    def mix(self, thrust_n: FloatArray, torque_body_nm: FloatArray) -> FloatArray:
        """(N,4) rotor thrusts [N] in [0, rotor_thrust_max_n] for collective thrust (N,) [N] and
        body FLU torques (N,3) [N m].

        Priorities when saturated (as PX4's multicopter mixer without airmode): roll/pitch are
        kept and the collective is shifted to fit; only if the roll/pitch spread alone exceeds
        the rotor range are they scaled down. Yaw comes last: it is scaled back until every
        rotor stays in range, so thrust, roll and pitch are unaffected by a large yaw demand.
        """
        hi = self.rotor_max_n
        thrust_n = np.asarray(thrust_n, dtype=float)
        # Fast path: nothing saturates, the plain inverse is exact.
        u = torque_body_nm @ self._cols_torque + (thrust_n * 0.25)[:, None]
        if u.min() >= 0.0 and u.max() <= hi:
            self.note_unsaturated(len(u))
            return u
        u_rp = torque_body_nm[:, :2] @ self._cols_rp  # (N,4), zero-mean per row
        spread = u_rp.max(axis=1) - u_rp.min(axis=1)
        scale = np.where(spread > hi, hi / np.maximum(spread, 1e-12), 1.0)
        u_rp = u_rp * scale[:, None]
        u = u_rp + (thrust_n * 0.25)[:, None]
        lo_gap = -u.min(axis=1)  # > 0: a rotor below zero, shift up
        hi_gap = u.max(axis=1) - hi  # > 0: a rotor above max, shift down
        shift = np.maximum(lo_gap, 0.0) - np.maximum(hi_gap, 0.0)
        u = u + shift[:, None]
        # Largest yaw fraction k in [0, 1] keeping 0 <= u + k y <= hi on every rotor.
        y = torque_body_nm[:, 2:3] * self._col_yaw  # (N,4)
        room = np.where(y > 0.0, hi - u, np.where(y < 0.0, u, np.inf))
        with np.errstate(divide="ignore", invalid="ignore"):
            k_each = np.where(y != 0.0, room / np.abs(y), np.inf)
        k = clamp(k_each.min(axis=1), 0.0, 1.0)
        u = u + k[:, None] * y
        rp_limited = scale < 1.0
        self.limited = np.stack((rp_limited, rp_limited, k < 1.0), axis=1)
        self.any_limited = bool(self.limited.any())
        return clamp(u, 0.0, hi)

    def note_unsaturated(self, n: int) -> None:
        """Record that the last mix of n vehicles delivered every axis in full (no rotor
        outside its range: the plain inverse, as computed by `mix` or a compiled kernel)."""
        if len(self._none_limited) != n:
            self._none_limited = np.zeros((n, 3), dtype=bool)
            self._none_limited.flags.writeable = False
        self.limited = self._none_limited
        self.any_limited = False

    def wrench(self, rotor_thrust_n: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Collective thrust (N,) [N] and body torques (N,3) [N m] of (N,4) rotor thrusts."""
        w = rotor_thrust_n @ self.alloc.T
        return w[:, 0], w[:, 1:]


def mix_x(thrust_n: FloatArray, torque_body_nm: FloatArray, params: VehicleParams) -> FloatArray:
    """X-configuration mixer: collective thrust (N,) [N] + body FLU torques (N,3) [N m] ->
    (N,4) rotor thrusts [N], saturated keeping thrust/roll/pitch before yaw (see XMixer.mix).

    Convenience form; controllers keep an XMixer to avoid re-inverting the allocation.
    """
    return XMixer(params).mix(np.atleast_1d(thrust_n), np.atleast_2d(torque_body_nm))
