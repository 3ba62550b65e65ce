"""JSBSim backend: the F450 quadcopter model shipped in the ``jsbsim`` package, one FGFDMExec per
vehicle, behind the FlightDynamics interface.

The F450's engines are, in JSBSim order, front-right, aft-left, front-left, aft-right: the
same order and spin directions as ``sim_bridge.flight.mixer`` (PX4 quad X). Rotor thrust
commands [N] become per-ESC commands 0..1 (``fcs/cmd{FR,AL,FL,AR}_ext_nd``; the model's own
stabiliser is left disengaged) through a static thrust-vs-throttle table measured once per
physics rate with the airframe held down (``forces/hold-down``) and cached.

Frames: JSBSim reports geodetic position, NED velocity and FRD body axes; they are converted to
the ENU/FLU FleetState with each vehicle's spawn point as a local tangent plane (WGS-84 radii,
exact to well under a millimetre over a few hundred metres). JSBSim's gear contact points sit
0.1524 m below the centre of gravity, so z = ground_z_m + h_agl - that height: z == ground_z_m
on the ground as in the rigid-body backend (minus the gear springs' ~2 mm compression).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import math
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import jsbsim
import numpy as np

from sim_bridge.flight.dynamics import WindModel, substeps_for, validate_rates
from sim_bridge.flight.params import VehicleParams
from sim_bridge.flight.rotation import quat_from_euler, quat_to_rotmat, rotmat_to_quat
from sim_bridge.flight.types import BoolArray, FleetState, FloatArray

MODEL = "F450"
LBF_TO_N = 4.4482216152605
FT_TO_M = 0.3048
SLUG_TO_KG = 14.59390293720636
SLUG_FT2_TO_KG_M2 = 1.3558179483314004
PENETRATION_LIMIT_M = 0.03  # deeper gear compression than any normal landing
ESC_INPUTS = ("fcs/cmdFR_ext_nd", "fcs/cmdAL_ext_nd", "fcs/cmdFL_ext_nd", "fcs/cmdAR_ext_nd")
ORIGIN_LAT_DEG = 47.397742  # PX4 SITL's default home (Zurich)
ORIGIN_LON_DEG = 8.545594
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
# NED <-> ENU (world) and FRD <-> FLU (body) axis swaps, each its own inverse.
NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])


_LIBC = ctypes.CDLL(ctypes.util.find_library("c"))


@contextlib.contextmanager
def _quiet_stdio() -> Iterator[None]:
    """Silence JSBSim's start-up banner and warnings, which it writes to fds 1 and 2."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        # JSBSim writes through C stdio, buffered when stdout is not a terminal: flush it
        # while it still points at /dev/null.
        _LIBC.fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _new_fdm(dt_s: float) -> jsbsim.FGFDMExec:
    with _quiet_stdio():
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model(MODEL):
            raise RuntimeError(f"jsbsim could not load the {MODEL} model")
    fdm.set_dt(dt_s)
    return fdm


def _model_dir() -> Path:
    return Path(jsbsim.get_default_root_dir()) / "aircraft" / MODEL


def _gear_height_m() -> float:
    """Height of the F450's contact points below its centre of gravity [m] (Gear.xml)."""
    root = ET.parse(_model_dir() / "Gear.xml").getroot()
    return -min(float(c.findtext("location/z", "0")) for c in root.iter("contact"))


def _arm_length_m() -> float:
    """Mean distance of the rotors from the centre of gravity [m] (Propulsion.xml)."""
    root = ET.parse(_model_dir() / "Propulsion.xml").getroot()
    arms = [
        math.hypot(float(t.findtext("location/x", "0")), float(t.findtext("location/y", "0")))
        for t in root.iter("thruster")
    ]
    return float(np.mean(arms))


@functools.lru_cache(maxsize=4)
def calibrate(physics_rate_hz: float) -> tuple[VehicleParams, FloatArray, FloatArray, float]:
    """Measure the held-down F450 once: (params, throttle table, thrust table [N] per rotor,
    gear height [m]). Thrust is monotonic in throttle, so the table inverts by interpolation.
    """
    dt = 1.0 / physics_rate_hz
    fdm = _new_fdm(dt)
    fdm["ic/lat-geod-deg"] = ORIGIN_LAT_DEG
    fdm["ic/long-gc-deg"] = ORIGIN_LON_DEG
    fdm["ic/terrain-elevation-ft"] = 0.0
    fdm["ic/h-agl-ft"] = 5.0
    with _quiet_stdio():
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["forces/hold-down"] = 1
        fdm.run()
    settle = round(1.5 * physics_rate_hz)

    def settle_at(cmds: tuple[float, float, float, float]) -> None:
        for name, c in zip(ESC_INPUTS, cmds, strict=True):
            fdm[name] = c
        for _ in range(settle):
            fdm.run()

    throttle = np.linspace(0.0, 1.0, 26)
    thrust = np.empty_like(throttle)
    for i, u in enumerate(throttle):
        settle_at((u, u, u, u))
        thrust[i] = -fdm["forces/fbz-prop-lbs"] * LBF_TO_N / 4.0
    # Yaw torque per unit thrust of one (CCW, front-right) rotor.
    settle_at((0.6, 0.0, 0.0, 0.0))
    drag_coeff = abs(fdm["moments/n-prop-lbsft"] * LBF_TO_N * FT_TO_M) / (
        fdm["propulsion/engine[0]/thrust-lbs"] * LBF_TO_N
    )
    # Rotor lag: time to 63 % of a thrust step 0.4 -> 0.6 of throttle.
    settle_at((0.4,) * 4)
    t0 = fdm["propulsion/engine[0]/thrust-lbs"]
    for name in ESC_INPUTS:
        fdm[name] = 0.6
    trace = []
    for _ in range(settle):
        fdm.run()
        trace.append(fdm["propulsion/engine[0]/thrust-lbs"])
    frac = (np.array(trace) - t0) / (trace[-1] - t0)
    tau = (int(np.argmax(frac >= 1.0 - math.exp(-1.0))) + 1) * dt
    # Aero.xml: drag = qbar S CD (CD = 1); linearised at 5 m/s for the controller's benefit.
    area_m2 = fdm["metrics/Sw-sqft"] * FT_TO_M**2
    lin_drag = 0.5 * 1.225 * area_m2 * 5.0
    params = VehicleParams(
        name="jsbsim-F450",
        mass_kg=fdm["inertia/mass-slugs"] * SLUG_TO_KG,
        inertia_kg_m2=np.array(
            [fdm[f"inertia/i{a}{a}-slugs_ft2"] for a in "xyz"]
        ) * SLUG_FT2_TO_KG_M2,
        arm_length_m=_arm_length_m(),
        rotor_thrust_max_n=float(thrust[-1]),
        rotor_drag_torque_coeff_m=float(drag_coeff),
        motor_time_constant_s=tau,
        linear_drag_coeff_n_s_m=np.full(3, lin_drag),
        angular_drag_coeff_n_m_s_rad=np.zeros(3),
    )
    return params, throttle, thrust, _gear_height_m()


class JSBSimFleet:
    """N JSBSim F450 instances (see the module docstring); rng drives the gusts."""

    def __init__(
        self,
        spawn_enu_m: FloatArray,
        *,
        physics_rate_hz: float = 250.0,
        control_rate_hz: float | None = None,
        ground_z_m: float = 0.0,
        spawn_yaw_rad: FloatArray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        validate_rates(physics_rate_hz, control_rate_hz)
        spawn = np.array(spawn_enu_m, dtype=float).reshape(-1, 3)
        self.n = len(spawn)
        self.physics_rate_hz = float(physics_rate_hz)
        self.ground_z_m = float(ground_z_m)
        self.params, self._thr_table, self._thrust_table, self._gear_h_m = calibrate(
            self.physics_rate_hz
        )
        self.wind = WindModel(self.n, rng if rng is not None else np.random.default_rng(0))
        self.motors_enabled = np.ones(self.n, dtype=bool)
        yaw = np.zeros(self.n) if spawn_yaw_rad is None else np.broadcast_to(spawn_yaw_rad, self.n)

        lat0 = math.radians(ORIGIN_LAT_DEG)
        sin2 = math.sin(lat0) ** 2
        prime_m = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin2)
        meridian_m = prime_m * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * sin2)
        self._m_per_rad_lat = meridian_m
        self._m_per_rad_lon = prime_m * math.cos(lat0)
        self._spawn_enu_m = spawn.copy()
        self._spawn_enu_m[:, 2] = np.maximum(spawn[:, 2], self.ground_z_m)
        self._fdms: list[jsbsim.FGFDMExec] = []
        self._lat0_rad = np.empty(self.n)
        self._lon0_rad = np.empty(self.n)
        for i in range(self.n):
            fdm = _new_fdm(1.0 / self.physics_rate_hz)
            # Every vehicle has its own tangent plane at the shared origin; spawn offsets are
            # applied in ENU here, so geodesy never mixes vehicles.
            fdm["ic/lat-geod-deg"] = ORIGIN_LAT_DEG
            fdm["ic/long-gc-deg"] = ORIGIN_LON_DEG
            fdm["ic/terrain-elevation-ft"] = 0.0
            height = self._spawn_enu_m[i, 2] - self.ground_z_m + self._gear_h_m
            fdm["ic/h-agl-ft"] = height / FT_TO_M
            fdm["ic/psi-true-deg"] = math.degrees(math.pi / 2.0 - yaw[i])
            with _quiet_stdio():
                if not fdm.run_ic():
                    raise RuntimeError("jsbsim F450 initial conditions failed")
                fdm["propulsion/set-running"] = -1
                for k in range(4):
                    fdm[f"fcs/throttle-cmd-norm[{k}]"] = 0.0
                if height <= self._gear_h_m:
                    # Let a vehicle spawned on the ground settle onto its gear springs.
                    for _ in range(round(0.2 * self.physics_rate_hz)):
                        fdm.run()
            self._lat0_rad[i] = fdm["position/lat-geod-rad"]
            self._lon0_rad[i] = fdm["position/long-gc-rad"]
            self._fdms.append(fdm)
        self.state = FleetState.at_rest(self._spawn_enu_m)
        self._read_state()
        self.state.rotor_thrust_n[:] = 0.0  # JSBSim reports stale thrust until its first run

    def throttle_for(self, rotor_thrust_n: FloatArray) -> FloatArray:
        """ESC command 0..1 giving the requested static rotor thrust [N] (any shape)."""
        return np.interp(rotor_thrust_n, self._thrust_table, self._thr_table)

    def step(self, rotor_thrust_cmd_n: FloatArray, dt_s: float) -> None:
        """Advance every FDM by dt_s (whole physics steps) holding (N,4) rotor commands [N]."""
        cmd = np.asarray(rotor_thrust_cmd_n, dtype=float)
        if cmd.shape != (self.n, 4):
            raise ValueError(f"rotor_thrust_cmd_n must have shape ({self.n}, 4), got {cmd.shape}")
        throttle = np.where(self.motors_enabled[:, None], self.throttle_for(cmd), 0.0)
        steps = substeps_for(dt_s, self.physics_rate_hz)
        h = 1.0 / self.physics_rate_hz
        for _ in range(steps):
            wind_ned = None
            if self.wind.active:
                wind_ned = self.wind.advance(h) @ NED_TO_ENU  # ENU -> NED (symmetric swap)
            for i, fdm in enumerate(self._fdms):
                for name, u in zip(ESC_INPUTS, throttle[i], strict=True):
                    fdm[name] = float(u)
                if wind_ned is not None:
                    fdm["atmosphere/wind-north-fps"] = wind_ned[i, 0] / FT_TO_M
                    fdm["atmosphere/wind-east-fps"] = wind_ned[i, 1] / FT_TO_M
                    fdm["atmosphere/wind-down-fps"] = wind_ned[i, 2] / FT_TO_M
                fdm.run()
                if fdm["position/h-agl-ft"] * FT_TO_M < self._gear_h_m - PENETRATION_LIMIT_M:
                    self._rest_on_ground(fdm)
        self._read_state()

    def _rest_on_ground(self, fdm: jsbsim.FGFDMExec) -> None:
        """Stop a vehicle that hit the ground too hard for the F450's gear springs.

        Those springs (3000 N/m) let a fall from a few metres sink through the terrain and
        catapult the airframe back up; instead, as in the rigid-body backend, the vehicle is
        re-initialised at rest on its gear, level, at its current horizontal position and yaw.
        """
        lat, lon = fdm["position/lat-geod-deg"], fdm["position/long-gc-deg"]
        psi = fdm["attitude/psi-deg"]
        with _quiet_stdio():
            for name, value in (
                ("ic/lat-geod-deg", lat), ("ic/long-gc-deg", lon),
                ("ic/h-agl-ft", self._gear_h_m / FT_TO_M), ("ic/psi-true-deg", psi),
                ("ic/phi-deg", 0.0), ("ic/theta-deg", 0.0),
                ("ic/u-fps", 0.0), ("ic/v-fps", 0.0), ("ic/w-fps", 0.0),
                ("ic/p-rad_sec", 0.0), ("ic/q-rad_sec", 0.0), ("ic/r-rad_sec", 0.0),
            ):
                fdm[name] = value
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1

    def set_motors_enabled(self, mask: BoolArray) -> None:
        """(N,) False stops those vehicles' rotors."""
        self.motors_enabled = np.broadcast_to(np.asarray(mask, dtype=bool), (self.n,)).copy()

    def set_wind(
        self,
        mean_enu_m_s: FloatArray,
        gust_std_m_s: float = 0.0,
        gust_time_constant_s: float = 2.0,
    ) -> None:
        """Constant wind (3,) or (N,3) [m/s ENU, where the air moves to] plus random gusts."""
        self.wind.configure(mean_enu_m_s, gust_std_m_s, gust_time_constant_s)
        if not self.wind.active:
            for fdm in self._fdms:
                for axis in ("north", "east", "down"):
                    fdm[f"atmosphere/wind-{axis}-fps"] = 0.0

    def _read_state(self) -> None:
        n = self.n
        raw = np.empty((n, 19))
        for i, fdm in enumerate(self._fdms):
            raw[i] = [
                fdm["position/lat-geod-rad"], fdm["position/long-gc-rad"],
                fdm["position/h-agl-ft"],
                fdm["velocities/v-north-fps"], fdm["velocities/v-east-fps"],
                fdm["velocities/v-down-fps"],
                fdm["attitude/phi-rad"], fdm["attitude/theta-rad"], fdm["attitude/psi-rad"],
                fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"],
                fdm["velocities/r-rad_sec"],
                fdm["propulsion/engine[0]/thrust-lbs"], fdm["propulsion/engine[1]/thrust-lbs"],
                fdm["propulsion/engine[2]/thrust-lbs"], fdm["propulsion/engine[3]/thrust-lbs"],
                fdm["gear/unit[0]/WOW"], fdm["gear/unit[1]/WOW"], fdm["gear/unit[2]/WOW"],
            ]
        s = self.state
        north = (raw[:, 0] - self._lat0_rad) * self._m_per_rad_lat
        east = (raw[:, 1] - self._lon0_rad) * self._m_per_rad_lon
        up = raw[:, 2] * FT_TO_M - self._gear_h_m
        s.pos_enu_m = self._spawn_enu_m + np.stack((east, north, up), axis=1)
        s.pos_enu_m[:, 2] = self.ground_z_m + up
        s.vel_enu_m_s = (raw[:, 3:6] * FT_TO_M) @ NED_TO_ENU
        r_ned_frd = quat_to_rotmat(quat_from_euler(raw[:, 6], raw[:, 7], raw[:, 8]))
        s.quat_wxyz = rotmat_to_quat(NED_TO_ENU @ r_ned_frd @ FRD_TO_FLU)
        s.omega_body_rad_s = raw[:, 9:12] @ FRD_TO_FLU
        s.rotor_thrust_n = raw[:, 12:16] * LBF_TO_N
        s.on_ground = np.asarray(raw[:, 16:19].any(axis=1), dtype=bool)
