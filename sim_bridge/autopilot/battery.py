"""Battery model: charge drained by rotor power, voltage from the state of charge, PX4 warnings.

Electrical power per rotor from momentum theory: P = T^1.5 / (FM * eta * sqrt(2 rho A)), with a
10-inch rotor disk (A = 0.0507 m^2), figure of merit FM 0.6 and motor/ESC efficiency 0.8, plus a
constant avionics load. A 1.5 kg quadrotor hovering draws about 175 W, i.e. 11 A at 16 V, so a
5000 mAh pack lasts about 27 min, as an X500 does. Voltage is linear in the state of charge
between ``n_cells * BAT1_V_EMPTY`` and ``n_cells * BAT1_V_CHARGED`` (16.2 V full at 4S, as PX4
SITL reports). The warning level only ever rises (PX4 latches it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum

_RHO_KG_M3 = 1.225
_DISK_AREA_M2 = 0.0507
_FIGURE_OF_MERIT = 0.6
_DRIVE_EFFICIENCY = 0.8
_AVIONICS_W = 5.0
_K_ROTOR = 1.0 / (
    _FIGURE_OF_MERIT * _DRIVE_EFFICIENCY * math.sqrt(2.0 * _RHO_KG_M3 * _DISK_AREA_M2)
)


class BatteryWarning(IntEnum):
    """PX4 battery_status warning levels (= MAV_BATTERY_CHARGE_STATE - 1 for OK..EMERGENCY)."""

    NONE = 0
    LOW = 1
    CRITICAL = 2
    EMERGENCY = 3


class Battery:
    """One battery pack. ``remaining`` is the state of charge, 0..1."""

    def __init__(self, capacity_mah: float, n_cells: int, v_charged: float, v_empty: float) -> None:
        self.capacity_mah = capacity_mah
        self.n_cells = n_cells
        self.v_charged = v_charged
        self.v_empty = v_empty
        self.consumed_mah = 0.0
        self.current_a = 0.0
        self.warning = BatteryWarning.NONE
        self.force_empty = False

    @property
    def remaining(self) -> float:
        """State of charge 0..1 (0 when a failure forces it empty)."""
        if self.force_empty or self.capacity_mah <= 0.0:
            return 0.0
        return max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def voltage_v(self) -> float:
        """Pack voltage, V."""
        return self.n_cells * (self.v_empty + (self.v_charged - self.v_empty) * self.remaining)

    def drain(self, rotor_thrusts_n: Sequence[float], powered: bool, dt_s: float) -> None:
        """Integrate the charge used over dt_s with the given rotor thrusts (N)."""
        power_w = _AVIONICS_W
        if powered:
            power_w += _K_ROTOR * sum([t**1.5 for t in rotor_thrusts_n if t > 0.0])
        self.current_a = power_w / max(self.voltage_v, 1.0)
        self.consumed_mah += self.current_a * dt_s / 3.6

    def set_remaining(self, fraction: float) -> None:
        """Jump the state of charge to ``fraction`` (failure injection)."""
        fraction = min(max(fraction, 0.0), 1.0)
        self.consumed_mah = (1.0 - fraction) * self.capacity_mah

    def update_warning(
        self, low: float, critical: float, emergency: float
    ) -> BatteryWarning | None:
        """Raise the latched warning from the thresholds; returns the new level if it rose."""
        rem = self.remaining
        level = BatteryWarning.NONE
        if rem < emergency:
            level = BatteryWarning.EMERGENCY
        elif rem < critical:
            level = BatteryWarning.CRITICAL
        elif rem < low:
            level = BatteryWarning.LOW
        if level > self.warning:
            self.warning = level
            return level
        return None
