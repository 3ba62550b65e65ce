"""Vehicle parameter file: the packaged default and loud validation."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from sim_bridge.flight.params import (
    VehicleParamsError,
    default_params_path,
    load_vehicle_params,
)


def test_default_is_an_x500_class_quadrotor_with_documented_fields() -> None:
    params = load_vehicle_params()
    assert 1.5 <= params.mass_kg <= 2.1
    assert 0.2 <= params.arm_length_m <= 0.3
    assert 0.4 < params.hover_thrust_norm < 0.7  # PX4 x500 MPC_THR_HOVER is 0.6
    doc = yaml.safe_load(default_params_path().read_text())
    assert all(entry["description"] and entry["unit"] for entry in doc.values())


def _write(tmp_path: Path, **changes: object) -> Path:
    doc = yaml.safe_load(default_params_path().read_text())
    for key, value in changes.items():
        if value is None:
            del doc[key]
        else:
            doc[key]["value"] = value
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"mass_kg": -1.0}, "mass_kg"),
        ({"inertia_kg_m2": [0.02, 0.02]}, "inertia_kg_m2"),
        ({"motor_time_constant_s": 0}, "motor_time_constant_s"),
        ({"rotor_thrust_max_n": 2.0}, "rotor_thrust_max_n"),  # cannot lift the mass
        ({"arm_length_m": None}, "arm_length_m"),
    ],
)
def test_bad_values_raise_value_error_naming_the_field(
    tmp_path: Path, changes: dict[str, object], field: str
) -> None:
    with pytest.raises(ValueError, match=field):
        load_vehicle_params(_write(tmp_path, **changes))


def test_missing_description_and_unknown_field_are_rejected(tmp_path: Path) -> None:
    doc = yaml.safe_load(default_params_path().read_text())
    del doc["mass_kg"]["description"]
    path = tmp_path / "v.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(VehicleParamsError, match=r"mass_kg.*description"):
        load_vehicle_params(path)
    doc = yaml.safe_load(default_params_path().read_text())
    doc["wingspan_m"] = {"value": 1.0, "description": "x", "unit": "m"}
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(VehicleParamsError, match="wingspan_m"):
        load_vehicle_params(path)


def test_params_are_read_only() -> None:
    params = load_vehicle_params()
    with pytest.raises(ValueError):
        np.asarray(params.inertia_kg_m2)[0] = 1.0
