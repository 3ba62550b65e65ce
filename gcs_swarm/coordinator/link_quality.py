"""Packets lost on the way from each vehicle, from MAVLink's sequence numbers.

Every MAVLink sender numbers its packets 0..255 in turn, per (system id, component id). A
packet whose number is ahead of the next expected one by k means k packets missing (counted
lost, as QGroundControl's link loss counts); one behind it (within half the range) is late:
if it is one of those counted missing it was reordered, not lost, and is taken back off the
losses; else it is a duplicate. Either way it is counted late and the expectation stays, so a
link that reorders (radio retries, jitter) is not reported as lossy.
"""

from __future__ import annotations

from dataclasses import dataclass

_HALF = 128  # a jump this large or more is a packet from the past, not a gap


@dataclass
class StreamCounts:
    """One sender's counts: packets received, lost (gaps), late or duplicated."""

    received: int = 0
    lost: int = 0
    late: int = 0

    @property
    def loss_fraction(self) -> float:
        """Lost / (received + lost): 0 before anything was heard."""
        sent = self.received + self.lost
        return self.lost / sent if sent else 0.0


class LinkQuality:
    """``note(sys_id, comp_id, seq)`` for every packet heard; ``of(sys_id)``: the vehicle's
    counts, its components summed (kept as they come: the live view asks every refresh)."""

    def __init__(self) -> None:
        self._next: dict[tuple[int, int], int] = {}  # next sequence number per sender
        #: numbers counted lost per sender that may still come late (up to half the range back)
        self._missing: dict[tuple[int, int], set[int]] = {}
        self._counts: dict[int, StreamCounts] = {}  # per vehicle

    def note(self, sys_id: int, comp_id: int, seq: int, *, radio: bool = True) -> None:
        """One packet heard. ``radio=False``: a packet that never crossed the vehicle's link
        (a lockstep simulator's status, sent past its link model): its number is followed
        (gaps before it are losses) but it is not counted as received."""
        counts = self._counts.get(sys_id)
        if counts is None:
            counts = self._counts[sys_id] = StreamCounts()
        if radio:
            counts.received += 1
        key = (sys_id, comp_id)
        expected = self._next.get(key)
        if expected is not None:
            gap = (seq - expected) & 0xFF
            missing = self._missing.get(key)
            if gap >= _HALF:
                counts.late += 1
                if missing is not None and seq in missing:  # reordered, not lost after all
                    missing.discard(seq)
                    counts.lost -= 1
                return
            if gap:
                counts.lost += gap
                if missing is None:
                    missing = self._missing[key] = set()
                missing.update((expected + k) & 0xFF for k in range(gap))
            if missing:  # numbers half the range behind are too old to come late now
                missing.difference_update((seq - _HALF - k) & 0xFF for k in range(gap + 1))
        self._next[key] = (seq + 1) & 0xFF

    def of(self, sys_id: int) -> StreamCounts:
        """The vehicle's counts over all its components (zeros if never heard)."""
        return self._counts.get(sys_id) or StreamCounts()

    def summary(self) -> dict[str, dict[str, float]]:
        """{system id: {received, lost, late, loss_fraction}} for `summary.json`."""
        return {str(sid): {"received": c.received, "lost": c.lost, "late": c.late,
                           "loss_fraction": round(c.loss_fraction, 6)}
                for sid, c in sorted(self._counts.items())}
