"""The one path table of the coordinator: how to reach each system id (sans-IO).

A path is (link index, peer address): the address a vehicle's packets came from on a
datagram link, or None on a point-to-point link (TCP, serial) and for a ``udpout`` link's
fixed remote. A vehicle heard on two paths (two radios, a mesh, mavlink-router beside a
direct link) has an alternate path, never an error: packets go to its primary path (the first
heard) while that stays fresh, else to the path it was heard on last, which becomes primary.

Two different vehicles set to the same system id are told apart from one vehicle on two paths
by their HEARTBEAT sequence numbers: one vehicle's heartbeat reaches every path with the same
number at about the same time, two vehicles' numbers run independently. A system id whose
paths have each carried several heartbeats within the last few seconds, none of them matched
on another path, is a conflict (``conflicts``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Iterable

Path = tuple[int, Hashable]
#: a primary path not heard for this long (mission s) gives way to a fresher alternate: well
#: inside PX4's offboard-loss timeout (COM_OF_LOSS_T, 1 s), and 9 missed packets of the 30 Hz
#: LOCAL_POSITION_NED stream the coordinator asks for
PATH_STALE_S = 0.3
#: heartbeats (1 Hz) compared between two paths: those of the last HEARTBEAT_WINDOW_S, once
#: each path has carried HEARTBEAT_SEQS_NEEDED of them
HEARTBEAT_WINDOW_S = 6.0
HEARTBEAT_SEQS_NEEDED = 4
#: one heartbeat on two paths arrives within this of itself (path latencies differ by less)
HEARTBEAT_MATCH_S = 0.5


class PathTable:
    """Paths per system id, and the paths to broadcast on (``fixed``: paths that exist
    before anything is heard, a ``udpout`` remote or a serial line)."""

    def __init__(self, fixed: Iterable[Path] = ()) -> None:
        self.fixed = list(fixed)
        self._heard_s: dict[int, dict[Path, float]] = {}  # sys id -> path -> last heard
        self._primary: dict[int, Path] = {}
        self._heartbeat_seqs: dict[int, dict[Path, deque[tuple[int, float]]]] = {}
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

    def heard_heartbeat(self, sys_id: int, path: Path, seq: int, now_s: float) -> None:
        """An autopilot HEARTBEAT from ``sys_id`` with sequence number ``seq`` on ``path``."""
        by_path = self._heartbeat_seqs.setdefault(sys_id, {})
        by_path.setdefault(path, deque()).append((seq, now_s))
        if len(by_path) < 2:
            return
        since = now_s - HEARTBEAT_WINDOW_S
        recent: list[deque[tuple[int, float]]] = []
        for seqs in by_path.values():
            while seqs and seqs[0][1] < since:
                seqs.popleft()
            if len(seqs) >= HEARTBEAT_SEQS_NEEDED:
                recent.append(seqs)
        if any(not _match(a, b) for k, a in enumerate(recent) for b in recent[k + 1:]):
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

    def route_many(self, sys_ids: list[int], now_s: float) -> list[Path | None]:
        """``[route(s, now_s) for s in sys_ids]``, a tick's setpoints at once (a vehicle
        heard on one path only, the usual case, is looked up without the freshness test)."""
        primary, heard, route = self._primary, self._heard_s, self.route
        out: list[Path | None] = []
        for sid in sys_ids:
            path = primary.get(sid)
            if path is not None and len(heard[sid]) != 1:
                path = route(sid, now_s)
            out.append(path)
        return out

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


def _match(a: Iterable[tuple[int, float]], b: Iterable[tuple[int, float]]) -> bool:
    """Some heartbeat (sequence number, time) of ``a`` arrived on ``b`` too, about then."""
    times: dict[int, list[float]] = {}
    for seq, t in b:
        times.setdefault(seq, []).append(t)
    return any(abs(t - u) <= HEARTBEAT_MATCH_S for seq, t in a for u in times.get(seq, ()))
