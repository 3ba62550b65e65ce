"""The ground station's half of the lockstep handshake with a simulator (sans-IO).

The simulator (``sim-bridge --lockstep``, `sim_bridge.lockstep`) steps its world only as far as
it has been granted, and each simulated vehicle reports SIM_LOCKSTEP_STATUS on its own path
after everything it emitted up to the time it reached. So the control tick at t_k runs once
every vehicle's status says it has stepped to the grant t_k: all of their telemetry up to t_k
is in, and the world will not move on until the tick's commands and the grant for t_{k+1}
have gone out (after the commands, on the same paths). Ticks fall on exact multiples of the
tick period, in integer microseconds: the same inputs give the same run, at any speed-up and
on any machine load.

Time here is simulation time, which in lockstep is the mission clock: `now_s` is the time the
world is stepping toward (the next tick); telemetry that arrives meanwhile is stamped with it.
"""

from __future__ import annotations

from collections.abc import Iterable

from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2

SIM_LOCKSTEP_STATUS = mavlink2.MAVLINK_MSG_ID_SIM_LOCKSTEP_STATUS
MAV_COMP_ID_AUTOPILOT1 = 1


class LockstepGate:
    """When the next control tick may run, and the grants that follow it.

    ``expected_ids``: the simulated vehicles' system ids (every one must report before the
    first tick; None: whoever reports). ``period_s``: the control tick period (mission s).
    """

    def __init__(self, expected_ids: Iterable[int] | None, period_s: float) -> None:
        if not period_s > 0:
            raise ValueError(f"tick period must be > 0 s, got {period_s}")
        self.expected = None if expected_ids is None else frozenset(expected_ids)
        self.period_us = round(period_s * 1e6)
        self.tick_us = 0  # the next tick's time
        self._reached_us: dict[int, int] = {}  # system id -> the grant its status reports
        self.statuses = 0

    @property
    def now_s(self) -> float:
        """Mission time: the next tick's, the one the simulator is stepping toward."""
        return self.tick_us * 1e-6

    @property
    def peers(self) -> list[int]:
        """System ids of every simulated vehicle heard from (each is granted)."""
        return sorted(self._reached_us)

    def on_status(self, sys_id: int, msg: MAVLinkMessage) -> list[tuple[int, MAVLinkMessage]]:
        """A SIM_LOCKSTEP_STATUS from vehicle ``sys_id`` (repeats and stale ones are fine:
        what a vehicle has reached never goes back). Returns the grant to send a vehicle
        heard for the first time after the first tick (the others already have theirs)."""
        self.statuses += 1
        grant = int(msg.grant_usec)
        new = sys_id not in self._reached_us
        if grant >= self._reached_us.get(sys_id, -1):
            self._reached_us[sys_id] = grant
        if new and self.tick_us > grant:
            return [(sys_id, self._grant(sys_id))]
        return []

    def due_s(self) -> float | None:
        """The next tick's time once every vehicle has stepped to it, else None (wait)."""
        reached = self._reached_us
        if not reached:
            return None
        ids = reached.keys() if self.expected is None else self.expected
        tick = self.tick_us
        for sid in ids:
            if reached.get(sid, -1) < tick:
                return None
        return tick * 1e-6

    def waiting_for(self) -> list[int]:
        """The vehicles the next tick waits for (for an operator message)."""
        ids = self._reached_us.keys() if self.expected is None else self.expected
        return sorted(s for s in ids if self._reached_us.get(s, -1) < self.tick_us)

    def advance(self) -> list[tuple[int, MAVLinkMessage]]:
        """Call after the tick at ``due_s()`` has queued its commands: the next tick's time,
        and (target system id, SIM_LOCKSTEP_GRANT) to send after them, one per vehicle."""
        self.tick_us += self.period_us
        return self.grants()

    def grants(self) -> list[tuple[int, MAVLinkMessage]]:
        """The grants for the next tick (again: after a grant may have been lost)."""
        return [(sid, self._grant(sid)) for sid in self.peers]

    def _grant(self, sys_id: int) -> MAVLinkMessage:
        return mavlink2.MAVLink_sim_lockstep_grant_message(
            sys_id, MAV_COMP_ID_AUTOPILOT1, self.tick_us)
