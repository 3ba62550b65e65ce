"""Factory for flight-dynamics backends (``--fdm rigid|jsbsim``)."""

from __future__ import annotations

from typing import Literal

import numpy as np

from sim_bridge.flight.dynamics import FlightDynamics
from sim_bridge.flight.params import VehicleParams
from sim_bridge.flight.rigid_body import RigidBodyFleet
from sim_bridge.flight.types import FloatArray

FdmKind = Literal["rigid", "jsbsim"]


def make_fleet(
    kind: FdmKind,
    spawn_enu_m: FloatArray,
    *,
    params: VehicleParams | None = None,
    physics_rate_hz: float = 250.0,
    control_rate_hz: float | None = None,
    ground_z_m: float = 0.0,
    spawn_yaw_rad: FloatArray | None = None,
    rng: np.random.Generator | None = None,
) -> FlightDynamics:
    """N vehicles (one per row of spawn_enu_m, (N,3) [m ENU]) on the chosen backend.

    ``params`` applies to the rigid-body backend only (default: x500.yaml); the JSBSim backend
    takes its parameters from the F450 model and rejects ``params``.
    """
    if kind == "rigid":
        return RigidBodyFleet(
            spawn_enu_m,
            params,
            physics_rate_hz=physics_rate_hz,
            control_rate_hz=control_rate_hz,
            ground_z_m=ground_z_m,
            spawn_yaw_rad=spawn_yaw_rad,
            rng=rng,
        )
    if kind == "jsbsim":
        if params is not None:
            raise ValueError("the jsbsim backend takes its vehicle parameters from the F450 model")
        from sim_bridge.flight.jsbsim_fleet import JSBSimFleet

        return JSBSimFleet(
            spawn_enu_m,
            physics_rate_hz=physics_rate_hz,
            control_rate_hz=control_rate_hz,
            ground_z_m=ground_z_m,
            spawn_yaw_rad=spawn_yaw_rad,
            rng=rng,
        )
    raise ValueError(f"unknown flight-dynamics backend {kind!r} (expected 'rigid' or 'jsbsim')")
