"""CommandSender: ACK matching, retries with confirmation, IN_PROGRESS, timeouts (virtual time)."""

from __future__ import annotations

import pytest
from vehicle_wire import command_ack

from gcs_swarm.vehicles.autopilots import PX4Strategy
from gcs_swarm.vehicles.commands import Command, CommandResult, CommandSender

GCS_SYS, GCS_COMP = 245, 190


def _arm(sys_id: int = 1) -> Command:
    return Command.of(sys_id, 1, PX4Strategy().arm(True), "arm")


def test_accepted_ack_finishes_the_matching_command_only() -> None:
    sender = CommandSender(GCS_SYS, GCS_COMP)
    a, b = _arm(1), _arm(2)
    (msg,) = sender.send(a, 0.0)
    assert msg.command == 400 and msg.target_system == 1 and msg.confirmation == 0
    sender.send(b, 0.0)
    # ACK from the wrong vehicle, wrong command, or addressed to another GCS: ignored
    assert sender.handle_ack(command_ack(3, 400, 0), 0.1) is None
    assert sender.handle_ack(command_ack(1, 176, 0), 0.1) is None
    assert sender.handle_ack(command_ack(1, 400, 0, target_system=255), 0.1) is None
    assert sender.handle_ack(command_ack(1, 400, 0, comp_id=2), 0.1) is None
    assert not a.done
    assert sender.handle_ack(command_ack(1, 400, 0), 0.2) is a
    assert a.result is CommandResult.ACCEPTED and a.finished_s == 0.2 and not b.done
    # target 0/0 is accepted too (MAVSDK does)
    assert sender.handle_ack(command_ack(2, 400, 1, target_system=0, target_component=0),
                             0.3) is b
    assert b.result is CommandResult.TEMPORARILY_REJECTED
    assert sender.take_outcomes() == [a, b] and sender.take_outcomes() == []


def test_retries_increment_confirmation_then_time_out_after_four_tries() -> None:
    sender = CommandSender(GCS_SYS, GCS_COMP)
    cmd = _arm()
    sent = [m.confirmation for m in sender.send(cmd, 0.0)]
    t = 0.0
    while not cmd.done and t < 10.0:
        t = round(t + 0.05, 2)
        sent += [m.confirmation for m in sender.poll(t)]
    assert sent == [0, 1, 2, 3]
    assert cmd.result is CommandResult.TIMEOUT
    assert cmd.finished_s == pytest.approx(2.0)  # 4 tries x 0.5 s, like MAVSDK
    assert sender.pending == [] and sender.next_deadline_s() == float("inf")


def test_in_progress_extends_the_deadline_and_late_accept_finishes() -> None:
    sender = CommandSender(GCS_SYS, GCS_COMP)
    cmd = _arm()
    sender.send(cmd, 0.0)
    assert sender.handle_ack(command_ack(1, 400, 5, progress=40), 0.4) is None
    assert cmd.progress == 40
    assert sender.poll(1.0) == []  # would have resent at 0.5 s without IN_PROGRESS
    assert sender.poll(1.95)  # deadline 0.4 + 1.5 s passed: resend
    assert sender.handle_ack(command_ack(1, 400, 0), 2.0) is cmd
    assert cmd.result is CommandResult.ACCEPTED and cmd.tries == 2


def test_ack_after_a_retry_and_supersede() -> None:
    sender = CommandSender(GCS_SYS, GCS_COMP)
    cmd = _arm()
    sender.send(cmd, 0.0)
    (retry,) = sender.poll(0.5)
    assert retry.confirmation == 1
    sender.handle_ack(command_ack(1, 400, 2), 0.6)
    assert cmd.result is CommandResult.DENIED and not cmd.result.ok
    first, second = _arm(), Command.of(1, 1, PX4Strategy().arm(False), "disarm")
    sender.send(first, 1.0)
    sender.send(second, 1.1)
    assert first.result is CommandResult.CANCELLED and not second.done
    with pytest.raises(ValueError):
        sender.send(second, 1.2)


def test_staggered_commands_each_retry_on_their_own_deadline() -> None:
    """poll skips the pending commands until the earliest deadline: every command still
    retries exactly on its own schedule (0.5 s tries), an ACK or an IN_PROGRESS between
    polls changes nothing for the others."""
    sender = CommandSender(GCS_SYS, GCS_COMP)
    cmds = []
    retries: dict[int, list[float]] = {}
    t = 0.0
    for step in range(120):
        t = round(step * 0.05, 2)
        if step < 20:
            cmd = _arm(step + 1)
            cmds.append(cmd)
            sender.send(cmd, t)
        if step == 25:
            sender.handle_ack(command_ack(3, 400, 0), t)  # vehicle 3 answers
            sender.handle_ack(command_ack(4, 400, 5, progress=10), t)  # 4 is on it
        for msg in sender.poll(t):
            retries.setdefault(msg.target_system, []).append(t)
    for k, cmd in enumerate(cmds):
        sid, sent_s = k + 1, round(k * 0.05, 2)
        if sid == 3:  # answered at 1.25 s, after its tries at 0.6 and 1.1 s
            assert retries[3] == [pytest.approx(x) for x in (0.6, 1.1)]
            assert cmd.result is CommandResult.ACCEPTED
        elif sid == 4:  # IN_PROGRESS at 1.25 s: the next try 3 x 0.5 s later, then timeout
            assert retries[4] == [pytest.approx(x) for x in (0.65, 1.15, 2.75)]
            assert cmd.result is CommandResult.TIMEOUT
            assert cmd.finished_s == pytest.approx(3.25)
        else:
            assert retries[sid] == [pytest.approx(sent_s + 0.5 * r) for r in (1, 2, 3)]
            assert cmd.result is CommandResult.TIMEOUT
            assert cmd.finished_s == pytest.approx(sent_s + 2.0)
