"""Failure injection: what can go wrong with a simulated vehicle.

The command-line spelling (``--fail 3:kill@21s``) is parsed by `sim_bridge.failures`.

Kinds:
- ``kill``: motors off for good (the vehicle falls) and its link goes silent;
- ``link-cut`` / ``link-ok``: link silent / link restored (loss and delay back to 0);
- ``link-loss=P``: drop a fraction P (0..1) of datagrams in both directions;
- ``link-delay=S``: delay every datagram by S seconds;
- ``battery=F``: the battery's state of charge jumps to F (0..1).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class FailureKind(Enum):
    KILL = "kill"
    LINK_CUT = "link-cut"
    LINK_OK = "link-ok"
    LINK_LOSS = "link-loss"
    LINK_DELAY = "link-delay"
    BATTERY = "battery"


_NEEDS_VALUE = {FailureKind.LINK_LOSS, FailureKind.LINK_DELAY, FailureKind.BATTERY}


class FailureSpecError(ValueError):
    """A ``--fail`` spec that does not parse."""


@dataclass(frozen=True)
class Failure:
    """One failure; ``value`` is the fraction / delay (s) / charge for the kinds that take one."""

    kind: FailureKind
    value: float = 0.0

    def __post_init__(self) -> None:
        fraction = self.kind in (FailureKind.LINK_LOSS, FailureKind.BATTERY)
        if fraction and not 0.0 <= self.value <= 1.0:
            raise FailureSpecError(f"{self.kind.value} needs a value in 0..1, got {self.value}")
        if self.kind == FailureKind.LINK_DELAY and self.value < 0.0:
            raise FailureSpecError(f"link-delay needs a value >= 0 s, got {self.value}")
