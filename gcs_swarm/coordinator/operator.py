"""Operator commands to a flying mission: pause and resume the task, land or send home one
vehicle, land all, abort.

Each goes through the mission policy, on the control tick, so it is logged (an event, with
the reason when refused), its vehicle commands take the coordinator's command path (ACK,
retry, the tlog) and it is refused while it would be unsafe (resume while a vehicle of the
mission is out of control in the air; one vehicle out when it is the last). Pause holds F(t)
where it is: task time stops, the deadline waits, the vehicles hold their cells.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from .policy import MissionPolicy

CommandName = Literal["pause", "resume", "land", "rtl", "land-all", "abort"]
COMMANDS: tuple[CommandName, ...] = ("pause", "resume", "land", "rtl", "land-all", "abort")
#: what each command does, for the operator's prompt and the event log
DESCRIPTIONS: dict[CommandName, str] = {
    "pause": "pause the task (F(t) holds)", "resume": "resume the task",
    "land": "land vehicle {sys_id}", "rtl": "send vehicle {sys_id} home",
    "land-all": "land every vehicle (ends the mission)",
    "abort": "abort the mission (its end action for every vehicle)"}


@dataclass(frozen=True)
class OperatorCommand:
    """One command; ``sys_id`` for the commands of one vehicle (land, rtl)."""

    name: CommandName
    sys_id: int | None = None

    def describe(self) -> str:
        """In words: "land vehicle 2"."""
        return DESCRIPTIONS[self.name].format(sys_id=self.sys_id)


@dataclass(frozen=True)
class CommandReply:
    """Whether the command was taken, and what the operator is told."""

    accepted: bool
    text: str


def apply_command(policy: MissionPolicy, now_s: float, cmd: OperatorCommand) -> CommandReply:
    """Carry ``cmd`` out on ``policy`` at mission time ``now_s``; a refusal is logged too."""
    refusal: str | None
    if cmd.name == "pause":
        refusal = policy.pause(now_s)
    elif cmd.name == "resume":
        refusal = policy.resume(now_s)
    elif cmd.name in ("land", "rtl"):
        if cmd.sys_id is None:
            refusal = "which vehicle? (a system id)"
        else:
            refusal = policy.release(now_s, cmd.sys_id, "land" if cmd.name == "land" else "rtl")
    elif policy.finished:
        refusal = "the mission is over"
    else:
        reason = f"operator: {cmd.describe()}"
        policy.stop(now_s, reason, "land" if cmd.name == "land-all" else None)
        refusal = None
    if refusal is not None:
        policy.note(f"operator: {cmd.describe()} refused: {refusal}", "warning")
        return CommandReply(False, f"{cmd.describe()}: refused: {refusal}")
    return CommandReply(True, f"{cmd.describe()}: done")
