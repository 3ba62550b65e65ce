"""The simulator's half of the lockstep handshake with a ground station (sans-IO).

As PX4 SITL steps its simulator only when PX4 has consumed the last sensor message, a
``sim-bridge --lockstep`` steps its world only as far as the ground station has granted:

- the ground station sends SIM_LOCKSTEP_GRANT(grant_usec) to every simulated vehicle after
  the commands of its control tick at t_k, granting t_{k+1};
- the world steps while its next physics step ends at or before the smallest grant of all
  vehicles (so every vehicle's commands up to then are in: each grant follows that vehicle's
  commands on the same path), never past it;
- then every vehicle sends SIM_LOCKSTEP_STATUS(time reached, grant) on its own path after
  everything it emitted up to then, so a ground station holding every vehicle's status for
  t_{k+1} holds all of their telemetry up to t_{k+1}; it is repeated while the world waits
  (a lost grant or a ground station that starts later is recovered, never stuck).

Time is simulation microseconds since the simulator started, integers on the wire.
"""

from __future__ import annotations

from gcs_swarm.mavlink import MAVLinkMessage, mavlink2

SIM_LOCKSTEP_GRANT = mavlink2.MAVLINK_MSG_ID_SIM_LOCKSTEP_GRANT
#: wall seconds between repeats of an unchanged status while the world waits for a grant
STATUS_REPEAT_WALL_S = 0.5
#: a physics step may end this close past a grant (float round-off of accumulated steps)
_EPS_S = 1e-9


class LockstepGrants:
    """The grants of the simulated vehicles (instance i has system id ``sys_ids[i]``)."""

    def __init__(self, sys_ids: list[int]) -> None:
        self._sys_ids = list(sys_ids)
        self._grant_us = [0] * len(sys_ids)
        self._reported: tuple[int, int] | None = None

    def receive(self, instance: int, msg: MAVLinkMessage) -> bool:
        """Take a SIM_LOCKSTEP_GRANT that arrived on vehicle ``instance``'s link (grants
        never go back: a late duplicate is ignored); True if it was addressed to it."""
        if msg.target_system not in (0, self._sys_ids[instance]):
            return False
        if msg.grant_usec > self._grant_us[instance]:
            self._grant_us[instance] = int(msg.grant_usec)
        return True

    @property
    def grant_us(self) -> int:
        """The time every vehicle has been granted, us (the smallest grant)."""
        return min(self._grant_us)

    def may_step(self, now_s: float, dt_s: float) -> bool:
        """True if a physics step from ``now_s`` ends within the grant."""
        return now_s + dt_s <= self.grant_us * 1e-6 + _EPS_S

    def status_due(self, now_s: float) -> bool:
        """True once per (time reached, grant) pair: the world is waiting at a new point."""
        point = (round(now_s * 1e6), self.grant_us)
        if point == self._reported:
            return False
        self._reported = point
        return True

    def status(self, now_s: float) -> MAVLinkMessage:
        """SIM_LOCKSTEP_STATUS for time ``now_s`` (each vehicle packs its own copy)."""
        return mavlink2.MAVLink_sim_lockstep_status_message(round(now_s * 1e6), self.grant_us)
