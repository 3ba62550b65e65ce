"""The terminal view's keys (`coordinator.keys.KeyCommands`): every command needs its key and
then y; a vehicle's id is typed and entered; anything else cancels."""

from __future__ import annotations

from gcs_swarm.coordinator.keys import HELP, KeyCommands
from gcs_swarm.coordinator.operator import OperatorCommand


def _type(keys: KeyCommands, text: str) -> list[OperatorCommand]:
    return [cmd for ch in text if (cmd := keys.feed(ch)) is not None]


def test_each_single_key_command_is_sent_only_once_confirmed() -> None:
    for key, name in (("p", "pause"), ("r", "resume"), ("L", "land-all"), ("a", "abort")):
        keys = KeyCommands()
        assert _type(keys, key) == []
        assert keys.prompt.endswith("? y to confirm, any other key cancels")
        assert _type(keys, "y") == [OperatorCommand(name)]
        assert keys.prompt.startswith("sent: ")


def test_a_vehicle_command_takes_its_system_id_then_enter_then_y() -> None:
    keys = KeyCommands()
    assert _type(keys, "l12\x7f3") == []  # 12, backspace, 3: vehicle 13
    assert keys.prompt.startswith("land vehicle: 13_")
    assert _type(keys, "\r") == []
    assert keys.prompt == "land vehicle 13? y to confirm, any other key cancels"
    assert _type(keys, "y") == [OperatorCommand("land", 13)]
    assert _type(keys, "h2\ry") == [OperatorCommand("rtl", 2)]


def test_anything_but_y_cancels_and_stray_keys_do_nothing() -> None:
    keys = KeyCommands()
    assert _type(keys, "Ln") == [] and keys.prompt.startswith("cancelled: land every vehicle")
    assert _type(keys, "a\x1b") == []  # Esc
    assert _type(keys, "l\x1by") == []  # Esc while typing an id, then a stray y
    assert _type(keys, "l\r") == [] and keys.prompt.startswith("land vehicle: _")  # no id yet
    assert _type(keys, "x\x1b") == []
    assert _type(keys, "zqk ") == [] and HELP in keys.prompt
