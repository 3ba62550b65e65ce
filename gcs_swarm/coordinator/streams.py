"""Telemetry stream requests with ACK and retry (sans-IO).

Each vehicle is asked, once it is connected, for its origin and home once
(MAV_CMD_REQUEST_MESSAGE) and for the stream rates the coordinator needs
(MAV_CMD_SET_MESSAGE_INTERVAL; rate 0 switches a default stream off). COMMAND_ACK names only
the command id, so two outstanding 511s to one vehicle could not be told apart: the requests of
a vehicle go one at a time through the fleet's command sender (its timeout and retries), the
next when the last has its answer. A REQUEST_MESSAGE refused because the vehicle has no such
message yet (PX4 denies HOME_POSITION before its home is set) is asked again
REQUEST_AGAIN_S later, up to REQUEST_TRIES times. What each request ended with is kept for the
summary.
"""

from __future__ import annotations

import heapq
from collections import Counter
from dataclasses import dataclass, field

from gcs_swarm.vehicles.autopilots.base import ModeCommand
from gcs_swarm.vehicles.commands import Command
from gcs_swarm.vehicles.fleet import Fleet

MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE = 511, 512
NAN = float("nan")
REQUEST_AGAIN_S = 1.0  # mission s
REQUEST_TRIES = 10


def interval_command(msg_id: int, rate_hz: float) -> ModeCommand:
    """SET_MESSAGE_INTERVAL for ``msg_id`` at ``rate_hz`` (0: off, interval -1)."""
    interval_us = 1e6 / rate_hz if rate_hz > 0 else -1.0
    return ModeCommand(MAV_CMD_SET_MESSAGE_INTERVAL,
                       (float(msg_id), interval_us, NAN, NAN, NAN, NAN, 0.0))


def request_command(msg_id: int) -> ModeCommand:
    """REQUEST_MESSAGE for one ``msg_id``."""
    return ModeCommand(MAV_CMD_REQUEST_MESSAGE, (float(msg_id), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


@dataclass
class _VehicleRequests:
    queue: list[tuple[str, ModeCommand]]
    current: Command | None = None
    #: REQUEST_MESSAGEs to ask again: (due mission time, label, command)
    again: list[tuple[float, str, ModeCommand]] = field(default_factory=list)
    tries: Counter[str] = field(default_factory=Counter)
    results: Counter[str] = field(default_factory=Counter)
    failed: list[str] = field(default_factory=list)


class StreamRequests:
    """The stream requests of every vehicle of a fleet.

    ``request_once``: message ids asked for once; ``rates_hz``: message id -> rate (0 = off).
    """

    def __init__(self, fleet: Fleet, request_once: tuple[int, ...],
                 rates_hz: dict[int, float]) -> None:
        self.fleet = fleet
        self._plan: list[tuple[str, ModeCommand]] = (
            [(f"request {m}", request_command(m)) for m in request_once]
            + [(f"interval {m} at {r:g} Hz", interval_command(m, r))
               for m, r in rates_hz.items()])
        self._by_id: dict[int, _VehicleRequests] = {}
        #: vehicles to look at in the next poll: those whose request finished, and when each
        #: REQUEST_MESSAGE is due again (mission s, system id; a heap)
        self._finished: set[int] = set()
        self._due: list[tuple[float, int]] = []

    def poll(self, now_s: float) -> None:
        """Start each connected vehicle's next request once its last one is answered.

        Only vehicles where something happened are looked at (a request finished, a repeat
        came due, the vehicle is new): most ticks, none."""
        fleet = self.fleet
        vehicles = fleet.vehicles
        touched = self._finished
        if len(self._by_id) != len(vehicles):
            touched.update(sid for sid in vehicles if sid not in self._by_id)
        due = self._due
        while due and due[0][0] <= now_s:
            touched.add(heapq.heappop(due)[1])
        if not touched:
            return
        self._finished = set()
        for sid, v in vehicles.items():  # in fleet order, as the requests always went out
            if sid not in touched or not v.connected:
                continue
            state = self._by_id.get(sid)
            if state is None:
                state = self._by_id[sid] = _VehicleRequests(list(self._plan))
            cur = state.current
            if cur is not None:
                if not cur.done:
                    continue
                state.current = None
                state.tries[cur.label] += 1
                spec = ModeCommand(cur.command, cur.params)
                if (cur.failed and cur.command == MAV_CMD_REQUEST_MESSAGE
                        and state.tries[cur.label] < REQUEST_TRIES):
                    state.again.append((now_s + REQUEST_AGAIN_S, cur.label, spec))
                else:
                    state.results[cur.result_name] += 1
                    if cur.failed:
                        state.failed.append(f"{cur.label}: {cur.result_name}")
            if state.again and state.again[0][0] <= now_s and not state.queue:
                _, label, spec = state.again.pop(0)
                state.queue.append((label, spec))
            if state.queue:
                label, spec = state.queue.pop(0)
                state.current = fleet.command(sid, spec, label, now_s)
                state.current.on_done = self._on_done
            if state.again and state.current is None:
                heapq.heappush(due, (state.again[0][0], sid))

    def _on_done(self, cmd: Command) -> None:
        self._finished.add(cmd.target_system)

    def done(self, sys_id: int) -> bool:
        """Every request of ``sys_id`` has its answer."""
        state = self._by_id.get(sys_id)
        return state is not None and not state.queue and not state.again and (
            state.current is None or state.current.done)

    def summary(self) -> dict[str, dict[str, object]]:
        """Per system id: how the requests ended (counts by result) and the failed ones."""
        return {str(sid): {"results": dict(s.results), "failed": list(s.failed)}
                for sid, s in sorted(self._by_id.items())}
