"""A simple per-vehicle energy estimate for a survey (issue 5's plan summary).

Model: a multicopter at survey speed (~1 m/s) draws about its hover power, so the energy of
a vehicle is P_hover x duration. Defaults: a 2 kg X500-class quadrotor, ~350 W in hover
(about 175 W/kg, typical of 10" props on 4S), against a 5000 mAh 4S pack (14.8 V nominal,
74 Wh) of which 80 % is usable so that it lands with a 20 % reserve. Take-off, climb and
landing add about a minute of hover, counted in ``overhead_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

HOVER_POWER_W = 350.0
BATTERY_WH = 74.0  # 5000 mAh x 14.8 V
USABLE_FRACTION = 0.8
OVERHEAD_S = 60.0  # take-off, climb to altitude, transit home, landing


@dataclass(frozen=True)
class EnergyEstimate:
    """Energy one vehicle needs for a survey, and how much of its battery that is."""

    energy_wh: float
    battery_wh: float
    usable_wh: float

    @property
    def battery_fraction(self) -> float:
        """Energy / nominal battery capacity (0..1, > 1 means impossible)."""
        return self.energy_wh / self.battery_wh

    @property
    def fits(self) -> bool:
        """True if the survey ends with the reserve still in the pack."""
        return self.energy_wh <= self.usable_wh


def estimate_energy(duration_s: float, *, hover_power_w: float = HOVER_POWER_W,
                    battery_wh: float = BATTERY_WH, usable_fraction: float = USABLE_FRACTION,
                    overhead_s: float = OVERHEAD_S) -> EnergyEstimate:
    """Energy per vehicle (Wh) for a survey of ``duration_s`` seconds of F(t) motion."""
    energy_wh = hover_power_w * (duration_s + overhead_s) / 3600.0
    return EnergyEstimate(energy_wh, battery_wh, battery_wh * usable_fraction)
