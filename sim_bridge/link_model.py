"""A seeded fault model for each direction of each simulated vehicle's link (sans-IO).

What the kernel's netem does to an interface, per packet and in simulation time (so a lockstep
run sees the same faults at any speed): Bernoulli loss, or bursty loss by netem's
Gilbert-Elliott model (``loss gemodel p r 1-h 1-k``); duplication; a fixed delay with uniform
jitter (``delay D J``: packets then overtake each other); reordering (``reorder P``: that
share of packets skips the delay); and black-hole windows (every packet lost between two
simulation times, as a radio shadow). The order of netem's own enqueue is kept: a duplicate is
decided first, then a loss removes one copy; each copy left gets its own delay.

``up`` is the ground station to the vehicle (commands, setpoints), ``down`` the vehicle to the
ground station (telemetry, acknowledgements).
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

DIRECTIONS = ("up", "down")


def _check_fraction(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a fraction in 0..1 (or 0..100%), got {value!r}")


@dataclass(frozen=True)
class GilbertElliott:
    """netem's ``loss gemodel p r 1-h 1-k``: per packet, a GOOD state moves to BAD with
    probability ``p`` and BAD back to GOOD with ``r``; a packet is lost with ``loss_bad``
    (1-h) in BAD and ``loss_good`` (1-k) in GOOD. Mean burst: 1/r packets in BAD."""

    p: float
    r: float
    loss_bad: float = 1.0
    loss_good: float = 0.0

    def __post_init__(self) -> None:
        for name in ("p", "r", "loss_bad", "loss_good"):
            _check_fraction(f"gemodel {name}", getattr(self, name))
        if self.p > 0.0 and self.r == 0.0:
            raise ValueError("gemodel r must be > 0 (else the link stays in BAD for good)")

    @property
    def mean_loss(self) -> float:
        """The stationary share of packets lost."""
        if self.p + self.r == 0.0:
            return self.loss_good
        return (self.r * self.loss_good + self.p * self.loss_bad) / (self.p + self.r)


@dataclass(frozen=True)
class LinkFaults:
    """The faults of one direction of one link (all off by default). Times in simulation s."""

    loss: float = 0.0
    burst: GilbertElliott | None = None
    duplicate: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reorder: float = 0.0
    #: [start, end) simulation-time windows in which every packet is lost
    blackholes: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            _check_fraction(name, getattr(self, name))
        if self.loss and self.burst is not None:
            raise ValueError("give either loss (Bernoulli) or a gemodel (bursty), not both")
        for name in ("delay_s", "jitter_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 60.0):
                raise ValueError(f"{name} must be 0..60 s, got {value!r}")
        if self.jitter_s > self.delay_s:
            raise ValueError(f"jitter {self.jitter_s:g} s exceeds the delay {self.delay_s:g} s "
                             "(a packet cannot arrive before it was sent)")
        if self.reorder and not self.delay_s:
            raise ValueError("reorder needs a delay (as netem: the reordered packets are the "
                             "ones that skip it)")
        for start, end in self.blackholes:
            if not (math.isfinite(start) and math.isfinite(end) and 0.0 <= start < end):
                raise ValueError(f"black-hole window {start!r}..{end!r} s is not a time span")

    @property
    def active(self) -> bool:
        """Whether any fault is configured (else the link is a perfect wire)."""
        return self != _NONE


_NONE = LinkFaults()


@dataclass
class LinkCounters:
    """What one direction's model did, in packets."""

    offered: int = 0
    lost: int = 0
    blackholed: int = 0
    duplicated: int = 0
    reordered: int = 0


class LinkChannel:
    """One direction of one vehicle's link. ``transmit(now_s)`` decides the fate of the next
    packet: the simulation times at which its copies arrive (none: lost; two: duplicated)."""

    def __init__(self, faults: LinkFaults, seed: str) -> None:
        self.faults = faults
        self.counters = LinkCounters()
        # random.Random with a str seed is the same sequence on every platform and run
        self._rng = random.Random(seed)
        self._bad = False  # Gilbert-Elliott state

    def transmit(self, now_s: float) -> tuple[float, ...]:
        """Arrival times (simulation s, >= now_s) of the copies of a packet sent at now_s."""
        f, c, rand = self.faults, self.counters, self._rng.random
        c.offered += 1
        for start, end in f.blackholes:
            if start <= now_s < end:
                c.blackholed += 1
                return ()
        copies = 1
        if f.duplicate and rand() < f.duplicate:
            copies += 1
        if self._lost(rand):
            copies -= 1
            c.lost += 1
        if copies == 0:
            return ()
        if copies == 2:
            c.duplicated += 1
        return tuple(self._arrival(now_s, rand) for _ in range(copies))

    def _lost(self, rand: Callable[[], float]) -> bool:
        f = self.faults
        ge = f.burst
        if ge is None:
            return bool(f.loss) and rand() < f.loss
        # netem's loss_gilb_ell: the state moves first, the loss uses the state it left
        if not self._bad:
            if rand() < ge.p:
                self._bad = True
            return bool(ge.loss_good) and rand() < ge.loss_good
        if rand() < ge.r:
            self._bad = False
        return rand() < ge.loss_bad

    def _arrival(self, now_s: float, rand: Callable[[], float]) -> float:
        f = self.faults
        if not f.delay_s:
            return now_s
        if f.reorder and rand() < f.reorder:
            self.counters.reordered += 1
            return now_s  # jumps ahead of the delayed packets
        delay = f.delay_s
        if f.jitter_s:
            delay += f.jitter_s * (2.0 * rand() - 1.0)  # netem: uniform in D +- J
        return now_s + delay


@dataclass(frozen=True)
class LinkRule:
    """Faults for one direction (``up``, ``down``) of one system id's link (None: every
    vehicle's)."""

    faults: LinkFaults
    direction: str
    sys_id: int | None = None

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, got {self.direction!r}")


@dataclass(frozen=True)
class LinkPlan:
    """Every vehicle's link faults: rules for one system id win over rules for every vehicle,
    a later rule over an earlier one of the same reach."""

    rules: tuple[LinkRule, ...] = ()
    seed: int = 0

    def faults(self, sys_id: int, direction: str) -> LinkFaults:
        """The faults of ``direction`` of vehicle ``sys_id``'s link."""
        chosen = _NONE
        for rule in self.rules:
            if rule.direction == direction and rule.sys_id is None:
                chosen = rule.faults
        for rule in self.rules:
            if rule.direction == direction and rule.sys_id == sys_id:
                chosen = rule.faults
        return chosen

    def channel(self, sys_id: int, direction: str) -> LinkChannel:
        """The seeded model of one direction of vehicle ``sys_id``'s link."""
        return LinkChannel(self.faults(sys_id, direction), f"{self.seed}:{sys_id}:{direction}")

    def sys_ids(self) -> Iterable[int]:
        """The system ids rules name one by one."""
        return {r.sys_id for r in self.rules if r.sys_id is not None}


class LinkSpecError(ValueError):
    """A ``--link`` spec that cannot be read (the message says why)."""


LINK_SPEC_HELP = ("[SYSID:][up|down|both:]KEY=VALUE[,KEY=VALUE...] with KEY loss, gemodel "
                  "(P/R[/LOSS_BAD[/LOSS_GOOD]]), duplicate, reorder (fractions: 0.3 or 30%), "
                  "delay, jitter (seconds: 0.15 or 0.15s), blackhole (START-END s, repeatable); "
                  "e.g. 2:down:loss=30%,delay=0.15s,jitter=0.05s")


_NUMBER = r"([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?s?)"
_WINDOW = re.compile(rf"^{_NUMBER}-{_NUMBER}$")


def _fraction(spec: str, text: str) -> float:
    try:
        return float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
    except ValueError:
        raise LinkSpecError(f"bad --link {spec!r}: {text!r} is not a fraction") from None


def _seconds(spec: str, text: str) -> float:
    try:
        return float(text[:-1] if text.endswith("s") else text)
    except ValueError:
        raise LinkSpecError(f"bad --link {spec!r}: {text!r} is not a time in seconds") from None


def parse_link(spec: str) -> list[LinkRule]:
    """One ``--link`` spec (`LINK_SPEC_HELP`) as its rules (two for ``both``, the default)."""
    head, _, body = spec.strip().rpartition(":") if "=" in spec else ("", "", "")
    if not body:
        raise LinkSpecError(f"bad --link {spec!r}: expected {LINK_SPEC_HELP}")
    sys_id: int | None = None
    directions: tuple[str, ...] = DIRECTIONS
    for part in filter(None, head.split(":")):
        if part in ("up", "down", "both"):
            directions = DIRECTIONS if part == "both" else (part,)
        elif part.isdigit() and 1 <= int(part) <= 255 and sys_id is None:
            sys_id = int(part)
        else:
            raise LinkSpecError(f"bad --link {spec!r}: {part!r} is neither a system id "
                                "(1..255) nor up, down or both")
    values: dict[str, object] = {}
    blackholes: list[tuple[float, float]] = []
    for item in body.split(","):
        key, eq, value = item.strip().partition("=")
        if not eq or not value:
            raise LinkSpecError(f"bad --link {spec!r}: {item!r} is not KEY=VALUE")
        if key in ("loss", "duplicate", "reorder"):
            values[key] = _fraction(spec, value)
        elif key in ("delay", "jitter"):
            values[f"{key}_s"] = _seconds(spec, value)
        elif key == "gemodel":
            parts = [_fraction(spec, v) for v in value.split("/")]
            if not 2 <= len(parts) <= 4:
                raise LinkSpecError(f"bad --link {spec!r}: gemodel is P/R[/LOSS_BAD[/LOSS_GOOD]]")
            try:
                values["burst"] = GilbertElliott(*parts)
            except ValueError as exc:
                raise LinkSpecError(f"bad --link {spec!r}: {exc}") from None
        elif key == "blackhole":
            window = _WINDOW.match(value)
            if window is None:
                raise LinkSpecError(f"bad --link {spec!r}: blackhole is START-END (seconds)")
            blackholes.append((_seconds(spec, window[1]), _seconds(spec, window[2])))
        else:
            raise LinkSpecError(f"bad --link {spec!r}: unknown key {key!r} (loss, gemodel, "
                                "duplicate, reorder, delay, jitter, blackhole)")
    try:
        faults = LinkFaults(**values, blackholes=tuple(blackholes))  # type: ignore[arg-type]
    except ValueError as exc:
        raise LinkSpecError(f"bad --link {spec!r}: {exc}") from None
    return [LinkRule(faults, d, sys_id) for d in directions]
