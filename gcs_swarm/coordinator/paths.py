"""The one path table of the coordinator: how to reach each system id (sans-IO).

A path is (link index, peer address): the address a vehicle's packets came from on a
datagram link, or None on a point-to-point link (TCP, serial) and for a ``udpout`` link's
fixed remote. A vehicle heard on two paths (two radios, a mesh, mavlink-router beside a
direct link) has an alternate path, never an error: packets go to its primary path (the first
heard) while that stays fresh, else to the path it was heard on last, which becomes primary.

Two different vehicles set to the same system id are told apart from one vehicle on two paths
by their HEARTBEAT sequence numbers: one vehicle's heartbeats reach every path with the same
numbers, two vehicles' numbers run independently. A system id whose paths have each carried
several heartbeats and share none of their numbers is a conflict (``conflicts``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Iterable

Path = tuple[int, Hashable]
#: a primary path not heard for this long (mission s) gives way to a fresher alternate
#: (PX4 streams LOCAL_POSITION_NED at >= 30 Hz to us: 1 s is 30 missed packets)
PATH_STALE_S = 1.0
#: heartbeat sequence numbers remembered per path, and how many each path needs before two
#: paths sharing none of them means two vehicles (1 Hz heartbeats: a few seconds)
HEARTBEAT_SEQS_KEPT = 8
HEARTBEAT_SEQS_NEEDED = 4


class PathTable:
    """Paths per system id, and the paths to broadcast on (``fixed``: paths that exist
    before anything is heard, a ``udpout`` remote or a serial line)."""

    def __init__(self, fixed: Iterable[Path] = ()) -> None:
        self.fixed = list(fixed)
        self._heard_s: dict[int, dict[Path, float]] = {}  # sys id -> path -> last heard
        self._primary: dict[int, Path] = {}
        self._heartbeat_seqs: dict[int, dict[Path, deque[int]]] = {}
        self.switches = 0  # times a vehicle's primary path changed
        #: system ids answered by two different vehicles (see the module docstring)
        self.conflicts: set[int] = set()

    def heard(self, sys_id: int, path: Path, now_s: float) -> None:
        """A valid packet from ``sys_id`` arrived on ``path``."""
        paths = self._heard_s.get(sys_id)
        if paths is None:
            self._heard_s[sys_id] = {path: now_s}
            self._primary[sys_id] = path
            return
        paths[path] = now_s

    def heard_heartbeat(self, sys_id: int, path: Path, seq: int) -> None:
        """An autopilot HEARTBEAT from ``sys_id`` with sequence number ``seq`` on ``path``."""
        seqs = self._heartbeat_seqs.setdefault(sys_id, {})
        mine = seqs.get(path)
        if mine is None:
            mine = seqs[path] = deque(maxlen=HEARTBEAT_SEQS_KEPT)
        mine.append(seq)
        if len(seqs) < 2 or len(mine) < HEARTBEAT_SEQS_NEEDED:
            return
        for other_path, other in seqs.items():
            if (other_path != path and len(other) >= HEARTBEAT_SEQS_NEEDED
                    and not set(mine) & set(other)):
                self.conflicts.add(sys_id)

    def route(self, sys_id: int, now_s: float) -> Path | None:
        """Where to send to ``sys_id`` now (None: never heard)."""
        primary = self._primary.get(sys_id)
        if primary is None:
            return None
        paths = self._heard_s[sys_id]
        if len(paths) == 1 or now_s - paths[primary] <= PATH_STALE_S:
            return primary
        fresh = max(paths, key=paths.__getitem__)
        if fresh != primary and paths[fresh] > paths[primary]:
            self._primary[sys_id] = fresh
            self.switches += 1
            return fresh
        return primary

    def paths_of(self, sys_id: int) -> list[Path]:
        """Every path ``sys_id`` was heard on, primary first."""
        primary = self._primary.get(sys_id)
        if primary is None:
            return []
        return [primary, *(p for p in self._heard_s[sys_id] if p != primary)]

    def broadcast(self) -> list[Path]:
        """Every distinct path: the fixed ones and each heard one (a GCS heartbeat)."""
        out = dict.fromkeys(self.fixed)
        for paths in self._heard_s.values():
            out.update(dict.fromkeys(paths))
        return list(out)
