"""Fleet: every vehicle proxy of a coordinator plus the one command sender and param reader
(sans-IO). Messages in with ``handle(msg, now_s, source)``; messages out collected in an
outbox as (target system id, message) for the app to pack and send on the right link.

Vehicles are keyed by system id, whatever link or address they arrive on (the coordinator
core's path table knows the paths, and which system ids two vehicles share: ``duplicates``).
"""

from __future__ import annotations

from collections.abc import Iterable

from gcs_swarm.mavlink.codec import Packable
from gcs_swarm.mavlink.dialect import MAVLinkMessage
from gcs_swarm.mission.domain import Origin

from .autopilots import strategy_for
from .autopilots.base import ModeCommand
from .commands import Command, CommandSender
from .params import ParamRead, ParamReader
from .proxy import HEARTBEAT, MAV_TYPE_GCS, FrameStack, VehicleProxy, refresh_enu

COMMAND_ACK, PARAM_VALUE = 77, 22
#: (target system id, message): a pymavlink message or a batch encoder's `PackedMessage`
Outgoing = tuple[int, Packable]


class Fleet:
    """Proxies by system id, commands and parameter reads for all of them.

    ``expected_ids``: only these system ids become vehicles (None: any autopilot heartbeat
    discovers a vehicle).
    """

    def __init__(
        self,
        own_system: int,
        own_component: int,
        mission_origin: Origin | None,
        *,
        expected_ids: Iterable[int] | None = None,
        command_timeout_s: float = 0.5,
        command_retries: int = 3,
    ) -> None:
        self.own_system = own_system
        self.own_component = own_component
        self.mission_origin = mission_origin
        self.expected_ids = None if expected_ids is None else frozenset(expected_ids)
        self.vehicles: dict[int, VehicleProxy] = {}
        self.commands = CommandSender(
            own_system, own_component, timeout_s=command_timeout_s, retries=command_retries
        )
        self.params = ParamReader()
        #: system ids answered by two different vehicles (set by the core's path table)
        self.duplicates: set[int] = set()
        self._outbox: list[Outgoing] = []
        self._frame_stack = FrameStack()

    def handle(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Route one decoded message: ACKs, parameter values, vehicle telemetry."""
        header = msg.get_header()
        sys_id = header.srcSystem
        if sys_id == self.own_system:
            return  # our own packets echoed by a router
        msg_id = msg.get_msgId()
        if msg_id == COMMAND_ACK:
            self.commands.handle_ack(msg, now_s)
            return
        if msg_id == PARAM_VALUE:
            self.params.handle_value(msg)
            return
        proxy = self.vehicles.get(sys_id)
        if proxy is None:
            if msg_id != HEARTBEAT or header.srcComponent != 1 or msg.type == MAV_TYPE_GCS:
                return
            if self.expected_ids is not None and sys_id not in self.expected_ids:
                return
            proxy = VehicleProxy(sys_id, strategy_for(int(msg.autopilot)), self.mission_origin)
            self.vehicles[sys_id] = proxy
        proxy.handle(msg, now_s)

    def set_mission_origin(self, origin: Origin) -> None:
        """Use ``origin`` as the mission origin for every vehicle (now and later ones)."""
        self.mission_origin = origin
        for proxy in self.vehicles.values():
            proxy.set_mission_origin(origin)

    def command(self, sys_id: int, spec: ModeCommand, label: str, now_s: float) -> Command:
        """Send a command to a vehicle's autopilot; the returned Command fills in its result."""
        cmd = Command.of(sys_id, 1, spec, label)
        self._outbox.extend((sys_id, m) for m in self.commands.send(cmd, now_s))
        return cmd

    def read_param(self, sys_id: int, name: str, now_s: float) -> ParamRead:
        """Start reading a parameter of a vehicle (in its autopilot's encoding)."""
        req, msgs = self.params.read(sys_id, 1, name, now_s, bytewise=self._bytewise(sys_id))
        self._outbox.extend((sys_id, m) for m in msgs)
        return req

    def write_param(self, sys_id: int, name: str, value: float, param_type: int,
                    now_s: float) -> ParamRead:
        """Start setting a parameter of a vehicle (the echo completes it)."""
        req, msgs = self.params.write(sys_id, 1, name, value, param_type, now_s,
                                      bytewise=self._bytewise(sys_id))
        self._outbox.extend((sys_id, m) for m in msgs)
        return req

    def _bytewise(self, sys_id: int) -> bool:
        proxy = self.vehicles.get(sys_id)
        return True if proxy is None else proxy.strategy.params_bytewise

    def send(self, sys_id: int, msg: MAVLinkMessage) -> None:
        """Queue any message for a vehicle (setpoints, message-interval requests)."""
        self._outbox.append((sys_id, msg))

    def send_many(self, sys_ids: Iterable[int], msgs: Iterable[Packable]) -> None:
        """Queue ``msgs[k]`` for ``sys_ids[k]`` (one setpoint per streamed vehicle)."""
        self._outbox.extend(zip(sys_ids, msgs, strict=True))

    def refresh_positions(self) -> None:
        """Convert every new position to the mission frame in one batch (see `refresh_enu`);
        call before reading ``pos_enu_m`` of many vehicles."""
        refresh_enu(self.vehicles.values(), self._frame_stack)

    def poll(self, now_s: float) -> None:
        """Retries and timeouts of commands and parameter reads (queued to the outbox)."""
        for msg in self.commands.poll(now_s):
            self._outbox.append((msg.target_system, msg))
        for msg in self.params.poll(now_s):
            self._outbox.append((msg.target_system, msg))

    def take_outbox(self) -> list[Outgoing]:
        """Everything queued since the last call, in order."""
        out, self._outbox = self._outbox, []
        return out
