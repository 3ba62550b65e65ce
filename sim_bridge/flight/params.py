"""Vehicle parameters of a quadrotor: a frozen record, loaded and validated from YAML.

The YAML file maps each field name to ``{value, description, unit}`` (see ``x500.yaml``, the
default: a Holybro X500-class quadrotor with the numbers of PX4's gz x500 SITL model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sim_bridge.flight.types import FloatArray

GRAVITY_M_S2 = 9.80665


class VehicleParamsError(ValueError):
    """A vehicle parameter file or value is invalid (the message names the field)."""


@dataclass(frozen=True, eq=False)
class VehicleParams:
    """Physical parameters of one quadrotor (all vehicles of a fleet share them).

    mass_kg: take-off mass [kg]; inertia_kg_m2: principal moments about body FLU x, y, z
    [kg m^2], shape (3,); arm_length_m: centre of mass to rotor axis [m]; rotor_thrust_max_n:
    thrust of one rotor at full command [N]; rotor_drag_torque_coeff_m: yaw torque per unit
    rotor thrust [m]; motor_time_constant_s: first-order rotor lag [s];
    linear_drag_coeff_n_s_m: body-frame linear drag [N s/m], shape (3,);
    angular_drag_coeff_n_m_s_rad: body-frame rotational damping [N m s/rad], shape (3,).
    """

    mass_kg: float
    inertia_kg_m2: FloatArray
    arm_length_m: float
    rotor_thrust_max_n: float
    rotor_drag_torque_coeff_m: float
    motor_time_constant_s: float
    linear_drag_coeff_n_s_m: FloatArray
    angular_drag_coeff_n_m_s_rad: FloatArray
    name: str = "quadrotor"

    def __post_init__(self) -> None:
        for name in ("mass_kg", "arm_length_m", "rotor_thrust_max_n", "motor_time_constant_s"):
            _require_positive(name, getattr(self, name))
        _require_finite_nonneg("rotor_drag_torque_coeff_m", self.rotor_drag_torque_coeff_m)
        for name in ("inertia_kg_m2", "linear_drag_coeff_n_s_m", "angular_drag_coeff_n_m_s_rad"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise VehicleParamsError(f"{name}: expected 3 finite numbers, got {arr.tolist()}")
            if np.any(arr < 0) or (name == "inertia_kg_m2" and np.any(arr <= 0)):
                raise VehicleParamsError(f"{name}: values must be positive, got {arr.tolist()}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if 4 * self.rotor_thrust_max_n <= self.mass_kg * GRAVITY_M_S2:
            raise VehicleParamsError(
                f"rotor_thrust_max_n: 4 x {self.rotor_thrust_max_n} N cannot lift "
                f"{self.mass_kg} kg"
            )

    @property
    def weight_n(self) -> float:
        """Weight at standard gravity [N]."""
        return self.mass_kg * GRAVITY_M_S2

    @property
    def thrust_max_n(self) -> float:
        """Collective thrust of all four rotors at full command [N]."""
        return 4.0 * self.rotor_thrust_max_n

    @property
    def hover_thrust_norm(self) -> float:
        """Collective thrust that balances the weight, as a fraction 0..1 of thrust_max_n."""
        return self.weight_n / self.thrust_max_n


def _require_positive(name: str, value: Any) -> None:
    if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise VehicleParamsError(f"{name}: expected a positive number, got {value!r}")


def _require_finite_nonneg(name: str, value: Any) -> None:
    if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise VehicleParamsError(f"{name}: expected a non-negative number, got {value!r}")


def default_params_path() -> Path:
    """Path of the packaged default parameter file (x500.yaml)."""
    return Path(str(resources.files("sim_bridge.flight").joinpath("x500.yaml")))


def load_vehicle_params(path: str | Path | None = None) -> VehicleParams:
    """Read VehicleParams from a YAML file (default: the packaged x500.yaml).

    Each top-level key is a field name mapped to ``{value, description, unit}``; unknown or
    missing fields, missing descriptions/units and bad values raise VehicleParamsError naming
    the file and the field.
    """
    file = Path(path) if path is not None else default_params_path()
    try:
        doc = yaml.safe_load(file.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise VehicleParamsError(f"{file}: cannot read vehicle parameters: {exc}") from exc
    if not isinstance(doc, dict):
        raise VehicleParamsError(f"{file}: expected a mapping of parameter names")
    known = {f.name for f in fields(VehicleParams)}
    required = known - {"name"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise VehicleParamsError(f"{file}: unknown field(s) {unknown}")
    missing = sorted(required - set(doc))
    if missing:
        raise VehicleParamsError(f"{file}: missing field(s) {missing}")
    values: dict[str, Any] = {}
    for key, entry in doc.items():
        if not isinstance(entry, dict) or "value" not in entry:
            raise VehicleParamsError(f"{file}: {key}: expected {{value, description, unit}}")
        for meta in ("description", "unit"):
            if not isinstance(entry.get(meta), str) or not entry[meta].strip():
                raise VehicleParamsError(f"{file}: {key}: missing '{meta}'")
        values[key] = entry["value"]
    try:
        return VehicleParams(**values)
    except VehicleParamsError as exc:
        raise VehicleParamsError(f"{file}: {exc}") from exc
