"""Failure injection: what can go wrong with a simulated vehicle, and the ``--fail`` spelling.

``--fail`` spec grammar (one failure per flag): ``INSTANCE:KIND[=VALUE]@TIME[s]`` with INSTANCE
the 0-based vehicle index and TIME simulation seconds, e.g. ``3:kill@21s``,
``0:link-loss=0.3@10``, ``1:link-delay=0.25@5s``, ``2:link-cut@30``, ``2:link-ok@40``,
``0:battery=0.1@12``.

Kinds:
- ``kill``: motors off for good (the vehicle falls) and its link goes silent;
- ``link-cut`` / ``link-ok``: link silent / link restored (loss and delay back to 0);
- ``link-loss=P``: drop a fraction P (0..1) of datagrams in both directions;
- ``link-delay=S``: delay every datagram by S seconds;
- ``battery=F``: the battery's state of charge jumps to F (0..1).
"""

from __future__ import annotations

import re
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


@dataclass(frozen=True)
class ScheduledFailure:
    """A failure of vehicle ``instance`` (0-based) at simulation time ``at_s``."""

    instance: int
    at_s: float
    failure: Failure


_SPEC = re.compile(
    r"^\s*(?P<inst>\d+)\s*:\s*(?P<kind>[a-z-]+)\s*(?:=\s*(?P<value>[-+0-9.eE]+))?\s*"
    r"@\s*(?P<at>[0-9.eE+]+)\s*s?\s*$"
)


def parse_failure_spec(spec: str) -> ScheduledFailure:
    """Parse ``INSTANCE:KIND[=VALUE]@TIME[s]`` (see the module docstring)."""
    match = _SPEC.match(spec)
    if match is None:
        raise FailureSpecError(
            f"bad failure spec {spec!r}: expected INSTANCE:KIND[=VALUE]@TIMEs, e.g. 3:kill@21s"
        )
    try:
        kind = FailureKind(match["kind"])
    except ValueError:
        kinds = ", ".join(k.value for k in FailureKind)
        raise FailureSpecError(
            f"bad failure kind {match['kind']!r} in {spec!r} ({kinds})"
        ) from None
    raw = match["value"]
    if kind in _NEEDS_VALUE and raw is None:
        raise FailureSpecError(f"{kind.value} needs a value in {spec!r}, e.g. {kind.value}=0.5")
    if kind not in _NEEDS_VALUE and raw is not None:
        raise FailureSpecError(f"{kind.value} takes no value in {spec!r}")
    try:
        value = float(raw) if raw is not None else 0.0
        at_s = float(match["at"])
    except ValueError:
        raise FailureSpecError(f"bad number in failure spec {spec!r}") from None
    return ScheduledFailure(int(match["inst"]), at_s, Failure(kind, value))
