"""F(t) in stages: a region motion that is replaced while the task runs.

A survey re-planned on vehicle loss (section 6.2: "changes to F(t) can be applied in real-time")
flies its first plan until the loss, then, possibly after holding F still while the new plan is
computed, the new plan. Each stage takes over at a task time ``since_s`` and runs its motion on
its own clock ``t - offset_s`` (the offset is the time F was held before it, so a plan made for
progress time p starts exactly where F was held).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.geometry.region import PlanarRegion

from .motion import RegionMotion, StaticRegion

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Stage:
    """``motion`` is F(t) from task time ``since_s`` on, evaluated at ``t - offset_s``."""

    since_s: float
    motion: RegionMotion
    offset_s: float = 0.0


class StagedMotion:
    """A `RegionMotion` whose later stages are appended as the task runs (see module doc).

    Stages must be appended in time order; a stage never changes what F was before it.
    """

    def __init__(self, first: RegionMotion) -> None:
        self.stages: list[Stage] = [Stage(0.0, first)]

    def append(self, since_s: float, motion: RegionMotion, offset_s: float = 0.0) -> None:
        """``motion`` takes over at task time ``since_s`` on the clock ``t - offset_s``."""
        if since_s < self.stages[-1].since_s:
            raise ValueError(f"stage at {since_s} s is before the last one "
                             f"({self.stages[-1].since_s} s)")
        self.stages.append(Stage(since_s, motion, offset_s))

    def hold(self, since_s: float) -> None:
        """Hold F still where it is at ``since_s`` (zero velocity) until the next stage."""
        region = self.region_at(since_s)
        self.append(since_s, StaticRegion(region, end_s=None))

    def _at(self, t_s: float) -> Stage:
        current = self.stages[0]
        for stage in self.stages:
            if t_s < stage.since_s:
                break
            current = stage
        return current

    @property
    def max_speed_m_s(self) -> float:
        return max(s.motion.max_speed_m_s for s in self.stages)

    @property
    def end_s(self) -> float | None:
        """When the last stage stops moving, task time (None while F is held)."""
        last = self.stages[-1]
        end = last.motion.end_s
        return None if end is None else end + last.offset_s

    def region_at(self, t_s: float) -> PlanarRegion:
        stage = self._at(t_s)
        return stage.motion.region_at(t_s - stage.offset_s)

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        stage = self._at(t_s)
        return stage.motion.velocity_of(t_s - stage.offset_s, pts_m)
