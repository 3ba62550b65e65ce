"""One command sender for every vehicle: COMMAND_LONG out, COMMAND_ACK matched, retried,
timed out (sans-IO; MAVSDK's ``MavlinkCommandSender`` behaviour).

- A command is matched by its ACK's ``command`` id and source system/component (the target we
  sent it to), and accepted if the ACK's target is us or 0 (MAVSDK accepts both).
- Each try waits ``timeout_s`` (0.5 s); then it is resent with ``confirmation`` incremented,
  up to ``retries`` (3) retransmissions, then it finishes as TIMEOUT. Nothing waits forever.
- IN_PROGRESS refreshes the deadline to ``timeout_s * retries`` (the command has arrived; give
  the vehicle as long as all retries would have taken) without counting a try.
- A new command with the same id to the same target supersedes the pending one (CANCELLED).

Use: ``msgs = sender.send(cmd, now_s)`` and transmit them; feed every COMMAND_ACK to
``handle_ack(msg, now_s)``; call ``poll(now_s)`` each tick and transmit what it returns;
``take_outcomes()`` returns the commands that finished since the last call. ``asyncio`` users
wrap this with `gcs_swarm.vehicles.command_awaiter`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2

from .autopilots.base import ModeCommand

DEFAULT_TIMEOUT_S = 0.5  # MAVSDK DEFAULT_TIMEOUT_S
DEFAULT_RETRIES = 3  # MAVSDK DEFAULT_RETRIES (retransmissions after the first try)


class CommandResult(enum.IntEnum):
    """MAV_RESULT values plus the local TIMEOUT/CANCELLED outcomes."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    MAV_CANCELLED = 6
    TIMEOUT = 1000
    CANCELLED = 1001

    @property
    def ok(self) -> bool:
        """True for ACCEPTED only."""
        return self is CommandResult.ACCEPTED


@dataclass(eq=False)
class Command:
    """One COMMAND_LONG to send, and its fate once it has been sent.

    ``result`` is None while pending; ``tries`` counts transmissions; ``finished_s`` is when
    it got its final result (mission-clock s), when ``on_done`` is called.
    """

    target_system: int
    target_component: int
    command: int
    params: tuple[float, float, float, float, float, float, float]
    label: str = ""
    result: CommandResult | None = None
    tries: int = 0
    progress: int | None = None
    sent_s: float | None = None
    finished_s: float | None = None
    #: called with the command once it has its final result (whoever waits on it need not
    #: poll ``done``)
    on_done: Callable[[Command], None] | None = field(default=None, repr=False)
    _deadline_s: float = field(default=math.inf, repr=False)

    @classmethod
    def of(
        cls, target_system: int, target_component: int, spec: ModeCommand, label: str = ""
    ) -> Command:
        """A command from a strategy's `ModeCommand`."""
        return cls(target_system, target_component, spec.command, spec.params, label)

    @property
    def done(self) -> bool:
        """True once the command has a final result."""
        return self.result is not None

    @property
    def failed(self) -> bool:
        """True once the command finished with anything but ACCEPTED."""
        return self.result is not None and self.result is not CommandResult.ACCEPTED

    @property
    def result_name(self) -> str:
        """The result in lower case ("accepted", "timeout", ...; "pending" while pending)."""
        return "pending" if self.result is None else self.result.name.lower()

    @property
    def key(self) -> tuple[int, int, int]:
        """(target system, target component, command id): what an ACK is matched on."""
        return self.target_system, self.target_component, self.command

    def message(self) -> MAVLinkMessage:
        """The COMMAND_LONG for the current try (confirmation = tries so far)."""
        p = self.params
        return mavlink2.MAVLink_command_long_message(
            self.target_system,
            self.target_component,
            self.command,
            min(self.tries, 255),
            p[0],
            p[1],
            p[2],
            p[3],
            p[4],
            p[5],
            p[6],
        )


class CommandSender:
    """Pending commands of one coordinator (sender ids ``own_system``/``own_component``)."""

    def __init__(
        self,
        own_system: int,
        own_component: int,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
    ) -> None:
        if timeout_s <= 0 or retries < 0:
            raise ValueError("timeout_s must be > 0 and retries >= 0")
        self.own_system = own_system
        self.own_component = own_component
        self.timeout_s = timeout_s
        self.retries = retries
        self._pending: dict[tuple[int, int, int], Command] = {}
        self._finished: list[Command] = []
        #: no pending try times out before this (mission s; a lower bound: an ACK that
        #: removes or extends a command leaves it in place)
        self._due_s = math.inf

    @property
    def pending(self) -> list[Command]:
        """Commands still waiting for their final result."""
        return list(self._pending.values())

    def send(self, cmd: Command, now_s: float) -> list[MAVLinkMessage]:
        """Register ``cmd`` and return the message(s) to transmit now."""
        if cmd.tries:
            raise ValueError(f"command {cmd} was already sent")
        old = self._pending.pop(cmd.key, None)
        if old is not None:
            self._finish(old, CommandResult.CANCELLED, now_s)
        msg = cmd.message()
        cmd.tries = 1
        cmd.sent_s = now_s
        cmd._deadline_s = now_s + self.timeout_s
        self._pending[cmd.key] = cmd
        self._due_s = min(self._due_s, cmd._deadline_s)
        return [msg]

    def handle_ack(self, msg: MAVLinkMessage, now_s: float) -> Command | None:
        """Match a COMMAND_ACK to its pending command; return it if this finished it."""
        if msg.target_system not in (0, self.own_system) or msg.target_component not in (
            0,
            self.own_component,
        ):
            return None  # an ACK for another GCS on the same link
        header = msg.get_header()
        cmd = self._pending.get((header.srcSystem, header.srcComponent, msg.command))
        if cmd is None:
            cmd = self._pending.get((header.srcSystem, 0, msg.command))  # sent to comp 0
        if cmd is None:
            return None
        try:
            result = CommandResult(msg.result)
        except ValueError:
            result = CommandResult.FAILED
        if result is CommandResult.IN_PROGRESS:
            cmd.progress = int(msg.progress)
            cmd._deadline_s = now_s + self.timeout_s * max(self.retries, 1)
            return None
        del self._pending[cmd.key]
        self._finish(cmd, result, now_s)
        return cmd

    def poll(self, now_s: float) -> list[MAVLinkMessage]:
        """Retransmit commands whose try timed out; finish those out of retries as TIMEOUT.

        Returns the messages to transmit now.
        """
        out: list[MAVLinkMessage] = []
        if now_s < self._due_s:  # the usual tick: no try has timed out
            return out
        self._due_s = math.inf  # rebuilt below (a `send` from an on_done callback joins in)
        for key, cmd in list(self._pending.items()):
            if now_s < cmd._deadline_s:
                self._due_s = min(self._due_s, cmd._deadline_s)
                continue
            if cmd.tries > self.retries:
                del self._pending[key]
                self._finish(cmd, CommandResult.TIMEOUT, now_s)
                continue
            out.append(cmd.message())
            cmd.tries += 1
            cmd._deadline_s = now_s + self.timeout_s
            self._due_s = min(self._due_s, cmd._deadline_s)
        return out

    def next_deadline_s(self) -> float:
        """The earliest time ``poll`` has something to do (inf when nothing is pending)."""
        return min((c._deadline_s for c in self._pending.values()), default=math.inf)

    def cancel_all(self, now_s: float) -> None:
        """Finish every pending command as CANCELLED (shutdown)."""
        for cmd in self._pending.values():
            self._finish(cmd, CommandResult.CANCELLED, now_s)
        self._pending.clear()

    def take_outcomes(self) -> list[Command]:
        """Commands finished since the last call, in finishing order."""
        out, self._finished = self._finished, []
        return out

    def _finish(self, cmd: Command, result: CommandResult, now_s: float) -> None:
        cmd.result = result
        cmd.finished_s = now_s
        self._finished.append(cmd)
        if cmd.on_done is not None:
            cmd.on_done(cmd)
