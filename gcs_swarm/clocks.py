"""The clocks `fly` runs the coordinator on (mission seconds; intervals on a monotonic clock).

- `MissionClock`: monotonic wall time x K (real vehicles and PX4 SITL: K = 1).
- `VehicleClock`: follows a free-running simulator's own time (``--connect`` at ``--speed
  K``), so a simulator that falls behind its speed slows the coordinator down with it instead
  of making healthy vehicles look lost.
- `LockstepClock`: the lockstep simulator's time, which only the control ticks advance.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

from gcs_swarm.coordinator.lockstep import LockstepGate


class Clock(Protocol):
    """Mission seconds now, and the wall seconds a span of them takes."""

    speed: float

    def start(self) -> None: ...
    def now_s(self) -> float: ...
    def wall_s(self, mission_s: float) -> float: ...


@dataclass
class MissionClock:
    """Mission seconds = monotonic wall seconds since start x ``speed`` (the simulator's K)."""

    speed: float = 1.0
    _t0: float = 0.0

    def start(self) -> None:
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speed

    def wall_s(self, mission_s: float) -> float:
        """Wall seconds a span of mission seconds takes."""
        return mission_s / self.speed


class VehicleClock(MissionClock):
    """A `MissionClock` that follows the simulator's own time (its vehicles' time_boot_ms,
    each vehicle's boot offset fixed at its first message): between messages it runs on at
    K x wall time, but never more than ``max_lead_s`` ahead of the simulator and never
    backwards, so a simulator that cannot keep up with ``--speed K`` slows the coordinator
    down with it."""

    def __init__(self, speed: float = 1.0, max_lead_s: float = 0.2) -> None:
        super().__init__(speed)
        self.max_lead_s = max_lead_s
        self._sim_s: float | None = None
        self._sim_wall: float = 0.0
        self._last_s = 0.0
        self._offset_s: dict[int, float] = {}

    def observe(self, sys_id: int, time_boot_ms: int) -> None:
        """A simulator timestamp (ms since that vehicle's boot) just received."""
        boot_s = time_boot_ms / 1000.0
        offset = self._offset_s.get(sys_id)
        if offset is None:
            offset = self._offset_s[sys_id] = self.now_s() - boot_s
        t = boot_s + offset
        if self._sim_s is None or t > self._sim_s:
            self._sim_s, self._sim_wall = t, time.monotonic()

    def now_s(self) -> float:
        if self._sim_s is None:
            est = super().now_s()
        else:
            ahead = (time.monotonic() - self._sim_wall) * self.speed
            est = self._sim_s + min(ahead, self.max_lead_s)
        self._last_s = max(self._last_s, est)
        return self._last_s


class LockstepClock:
    """Mission time of a lockstep run: the simulator's, which the gate advances one control
    tick at a time (`LockstepGate.now_s`). ``speed`` (the simulator's pace, inf for ``max``)
    converts mission spans to the wall time they take at most."""

    def __init__(self, gate: LockstepGate, speed: float) -> None:
        self.gate = gate
        self.speed = speed

    def start(self) -> None:
        """Nothing to start: the simulator's time starts at 0."""

    def now_s(self) -> float:
        return self.gate.now_s

    def wall_s(self, mission_s: float) -> float:
        """Wall seconds a span of mission seconds takes at the simulator's pace (0 at max)."""
        return 0.0 if math.isinf(self.speed) else mission_s / self.speed
