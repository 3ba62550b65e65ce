"""PX4 parameters of the stand-in: names, types, v1.16 defaults, and the MAVLink PARAM encoding.

INT32 parameters travel byte-wise (PX4's ``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): the
int's four bytes are put into PARAM_VALUE's float field unchanged, which MAVSDK expects for
every autopilot but ArduPilot.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
_INT_TYPES = frozenset(
    {
        mavlink.MAV_PARAM_TYPE_UINT8,
        mavlink.MAV_PARAM_TYPE_INT8,
        mavlink.MAV_PARAM_TYPE_UINT16,
        mavlink.MAV_PARAM_TYPE_INT16,
        mavlink.MAV_PARAM_TYPE_UINT32,
        mavlink.MAV_PARAM_TYPE_INT32,
    }
)


class UnknownParamError(KeyError):
    """A parameter name or index the vehicle does not have."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: PX4 name (<= 16 chars), MAVLink type, default, unit/meaning."""

    name: str
    param_type: int
    default: float
    description: str


def _r(name: str, default: float, description: str) -> ParamSpec:
    return ParamSpec(name, REAL32, float(default), description)


def _i(name: str, default: int, description: str) -> ParamSpec:
    return ParamSpec(name, INT32, float(default), description)


#: Every parameter the stand-in exposes, in PARAM_REQUEST_LIST order (PX4 sorts by name).
PARAM_SPECS: tuple[ParamSpec, ...] = tuple(
    sorted(
        (
            _r("BAT1_CAPACITY", 5000.0, "battery capacity, mAh"),
            _i("BAT1_N_CELLS", 4, "number of series cells"),
            _r("BAT1_V_CHARGED", 4.05, "cell voltage when full, V"),
            _r("BAT1_V_EMPTY", 3.6, "cell voltage when empty, V"),
            _r("BAT_CRIT_THR", 0.07, "critical battery level, fraction"),
            _r("BAT_EMERGEN_THR", 0.05, "emergency battery level, fraction"),
            _r("BAT_LOW_THR", 0.15, "low battery level, fraction"),
            _r("COM_DISARM_LAND", 2.0, "auto-disarm delay after landing, s (<0 off)"),
            _r("COM_DISARM_PRFLT", 10.0, "auto-disarm delay after arming without takeoff, s"),
            _i("COM_DL_LOSS_T", 10, "GCS data-link loss timeout, s"),
            _r("COM_SPOOLUP_TIME", 1.0, "motor spool-up time after arming before take-off, s"),
            _r("COM_FAIL_ACT_T", 5.0, "hold delay before a deferrable failsafe action, s"),
            _i("COM_HOME_EN", 1, "home position enabled"),
            _i("COM_LOW_BAT_ACT", 0, "battery failsafe: 0 warn, 2 land, 3 return/land"),
            _i("COM_OBL_RC_ACT", 0,
               "offboard loss: 0 pos,1 alt,2 stab,3 RTL,4 land,5 hold,6 term,7 disarm"),
            _r("COM_OF_LOSS_T", 1.0, "offboard setpoint timeout, s"),
            _i("COM_RCL_EXCEPT", 0, "RC loss exceptions bitmask"),
            _i("COM_RC_IN_MODE", 1, "manual control source: 1 = MAVLink joystick only (SITL)"),
            _i("GF_ACTION", 2, "geofence action: 0 none,1 warn,2 hold,3 RTL,4 terminate,5 land"),
            _r("GF_MAX_HOR_DIST", 0.0, "max horizontal distance from home, m (0 off)"),
            _r("GF_MAX_VER_DIST", 0.0, "max height above home, m (0 off)"),
            _i("MAV_FWDEXTSP", 1, "forward external setpoints"),
            _i("MAV_PROTO_VER", 2, "MAVLink protocol version"),
            _i("MAV_SYS_ID", 1, "MAVLink system id"),
            _i("MAV_TYPE", 2, "MAV_TYPE (2 quadrotor)"),
            _r("MIS_TAKEOFF_ALT", 2.5, "takeoff altitude above home, m"),
            _r("MPC_ACC_DOWN_MAX", 3.0, "max downward acceleration in auto modes, m/s^2"),
            _r("MPC_ACC_HOR", 3.0, "horizontal acceleration in auto modes, m/s^2"),
            _r("MPC_ACC_UP_MAX", 4.0, "max upward acceleration in auto modes, m/s^2"),
            _r("MPC_LAND_ALT1", 10.0, "height above home where landing slow-down starts, m"),
            _r("MPC_LAND_ALT2", 5.0, "height above home below which MPC_LAND_SPEED applies, m"),
            _r("MPC_LAND_SPEED", 0.7, "final landing descent speed, m/s"),
            _r("MPC_TKO_RAMP_T", 3.0, "take-off ramp: climb-speed limit 0 -> MPC_TKO_SPEED, s"),
            _r("MPC_TKO_SPEED", 1.5, "takeoff climb speed, m/s"),
            _r("MPC_XY_CRUISE", 5.0, "horizontal cruise speed in auto modes, m/s"),
            _r("MPC_XY_VEL_MAX", 12.0, "max horizontal velocity, m/s"),
            _r("MPC_Z_VEL_MAX_DN", 1.5, "max descent velocity, m/s"),
            _r("MPC_Z_VEL_MAX_UP", 3.0, "max climb velocity, m/s"),
            _r("MPC_Z_VEL_P_ACC", 4.0, "vertical velocity P gain, (m/s^2)/(m/s)"),
            _r("MPC_Z_V_AUTO_DN", 1.5, "descent velocity in auto modes, m/s"),
            _r("MPC_Z_V_AUTO_UP", 3.0, "climb velocity in auto modes, m/s"),
            _r("NAV_ACC_RAD", 2.0, "horizontal acceptance radius, m"),
            _i("NAV_DLL_ACT", 0, "data-link loss: 0 off,1 hold,2 RTL,3 land,5 term,6 lockdown"),
            _r("NAV_MC_ALT_RAD", 0.8, "altitude acceptance radius, m"),
            _i("NAV_RCL_ACT", 2, "RC loss action (unused: no RC in SITL)"),
            _r("RTL_DESCEND_ALT", 30.0, "RTL loiter altitude above home before landing, m"),
            _r("RTL_RETURN_ALT", 60.0, "RTL return altitude above home, m"),
            _i("SYS_FAILURE_EN", 0, "allow MAV_CMD_INJECT_FAILURE"),
        ),
        key=lambda s: s.name,
    )
)

_SPEC_BY_NAME = {s.name: s for s in PARAM_SPECS}


def float_bits_from_int(value: int) -> float:
    """INT32 value byte-wise in a float32 field (may be NaN-patterned; pymavlink keeps the bits)."""
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def int_from_float_bits(value: float) -> int:
    """Inverse of :func:`float_bits_from_int`."""
    return int(struct.unpack("<i", struct.pack("<f", value))[0])


class ParamStore:
    """Current parameter values of one vehicle; reads are plain dict look-ups."""

    def __init__(self, system_id: int, overrides: dict[str, float] | None = None) -> None:
        self._values: dict[str, float] = {s.name: s.default for s in PARAM_SPECS}
        self._values["MAV_SYS_ID"] = float(system_id)
        #: Incremented on every set, so consumers can cache what they derive from params.
        self.version = 0
        self._names = [s.name for s in PARAM_SPECS]
        self._index = {name: i for i, name in enumerate(self._names)}
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __contains__(self, name: object) -> bool:
        return name in self._values

    def __len__(self) -> int:
        return len(self._names)

    def set(self, name: str, value: float) -> float:
        """Set a parameter (ints are rounded); returns the stored value."""
        spec = _SPEC_BY_NAME.get(name)
        if spec is None:
            raise UnknownParamError(name)
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name}: non-finite value {value}")
        self._values[name] = float(round(value)) if spec.param_type == INT32 else value
        self.version += 1
        return self._values[name]

    def name_at(self, index: int) -> str:
        """Name of the parameter at PARAM_REQUEST_LIST index ``index``."""
        if not 0 <= index < len(self._names):
            raise UnknownParamError(index)
        return self._names[index]

    def decode_set(self, name: str, wire_value: float, wire_type: int) -> float:
        """Value a PARAM_SET means: byte-wise ints for int wire types, else the float itself."""
        spec = _SPEC_BY_NAME.get(name)
        if spec is None:
            raise UnknownParamError(name)
        if wire_type in _INT_TYPES:
            return float(int_from_float_bits(wire_value))
        return float(wire_value)

    def param_value(self, name: str) -> mavlink.MAVLink_param_value_message:
        """PARAM_VALUE for ``name`` with its type, index and the total count."""
        spec = _SPEC_BY_NAME.get(name)
        if spec is None:
            raise UnknownParamError(name)
        value = self._values[name]
        wire = float_bits_from_int(int(value)) if spec.param_type == INT32 else value
        return mavlink.MAVLink_param_value_message(
            param_id=name.encode("ascii"),
            param_value=wire,
            param_type=spec.param_type,
            param_count=len(self._names),
            param_index=self._index[name],
        )

    def all_param_values(self) -> list[mavlink.MAVLink_param_value_message]:
        """Every PARAM_VALUE, in index order (the answer to PARAM_REQUEST_LIST)."""
        return [self.param_value(name) for name in self._names]
