"""Simulation clock: time advances only by physics steps, paced against a monotonic wall clock.

``speed`` K means sim time = K x wall time while the machine keeps up; K = inf (``--speed
max``, lockstep only) sets no pace at all: the ground station's grants alone hold the world
back. Physics never reads the wall clock, so the same seed and inputs give the same trajectory
at any K. When the loop falls behind by more than ``max_lag_s`` of simulation time, the clock
re-anchors (drops the debt) and records that it runs slower than asked; it never tries to
catch up in a burst.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class SimClock:
    """Simulation time in seconds since boot (``now_s``), paced at ``speed`` x wall time."""

    def __init__(
        self,
        speed: float = 1.0,
        *,
        wall_s: Callable[[], float] = time.monotonic,
        max_lag_s: float = 0.25,
    ) -> None:
        if not (speed > 0 and not math.isnan(speed)):
            raise ValueError(f"speed must be a positive number (or inf), got {speed}")
        self.speed = speed
        self._wall_s = wall_s
        self._max_lag_s = max_lag_s
        self.now_s = 0.0
        self._anchor_wall_s = wall_s()
        self._anchor_sim_s = 0.0
        self._start_wall_s = self._anchor_wall_s
        #: times the clock re-anchored because the loop could not keep up
        self.rebases = 0

    def start(self) -> None:
        """(Re)start pacing from now: sim time ``now_s`` corresponds to the current wall time."""
        self._anchor_wall_s = self._start_wall_s = self._wall_s()
        self._anchor_sim_s = self.now_s

    def advance(self, dt_s: float) -> None:
        """Advance simulation time by one physics step of dt_s seconds."""
        self.now_s += dt_s

    @property
    def unpaced(self) -> bool:
        """No wall-clock pace (speed inf)."""
        return math.isinf(self.speed)

    def target_s(self) -> float:
        """The simulation time the wall clock says we should have reached."""
        if self.unpaced:
            return math.inf
        return self._anchor_sim_s + (self._wall_s() - self._anchor_wall_s) * self.speed

    def lag_s(self) -> float:
        """How far simulation time is behind its target (s of sim time; <= 0 when ahead)."""
        return self.target_s() - self.now_s

    def wall_until_s(self, sim_s: float) -> float:
        """Wall seconds until simulation time sim_s is due (0 if already due)."""
        if self.unpaced:
            return 0.0
        return max(0.0, (sim_s - self.target_s()) / self.speed)

    def check_lag(self) -> bool:
        """Re-anchor if behind by more than max_lag_s; True if it had to (the loop is slow)."""
        if not self.unpaced and self.lag_s() > self._max_lag_s:
            self._anchor_wall_s = self._wall_s()
            self._anchor_sim_s = self.now_s
            self.rebases += 1
            return True
        return False

    def real_time_factor(self) -> float:
        """Simulation seconds per wall second since ``start`` (the achieved speed)."""
        wall = self._wall_s() - self._start_wall_s
        return self.now_s / wall if wall > 0 else 0.0
