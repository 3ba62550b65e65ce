"""The terminal view's keys: operator commands typed on the keyboard, each confirmed.

    p  pause the task          r  resume it
    l  land one vehicle        h  send one vehicle home   (then its system id and Enter)
    L  land every vehicle      a  abort the mission
    then y to confirm; anything else (Esc, n) cancels.

`KeyCommands` is the pure part (characters in, a prompt and at most one confirmed
`OperatorCommand` out); `KeyReader` reads a terminal in cbreak mode on a daemon thread (Ctrl-C
still interrupts: signals stay on) and restores the terminal when it stops. The commands are
carried out by the control loop's thread, between ticks (`FlyApp`), never by the reader.
"""

from __future__ import annotations

import contextlib
import os
import queue
import select
import termios
import threading
import tty
from dataclasses import dataclass

from .operator import CommandName, OperatorCommand

HELP = "keys: p pause  r resume  l land one  h home one  L land all  a abort"
_SINGLE: dict[str, CommandName] = {"p": "pause", "r": "resume", "L": "land-all", "a": "abort"}
_ONE_VEHICLE: dict[str, CommandName] = {"l": "land", "h": "rtl"}
_MAX_ID_DIGITS = 3  # MAVLink system ids are 1..255


@dataclass
class KeyCommands:
    """The key state machine: ``feed(ch)`` for each character typed; ``prompt`` is what the
    view shows (the help line when idle)."""

    prompt: str = HELP
    _pending: OperatorCommand | None = None
    _id_for: CommandName | None = None
    _digits: str = ""

    def feed(self, ch: str) -> OperatorCommand | None:
        """One character; returns the command it confirmed, if any."""
        if self._pending is not None:  # waiting for y
            cmd, self._pending = self._pending, None
            if ch in ("y", "Y"):
                self.prompt = f"sent: {cmd.describe()}"
                return cmd
            self.prompt = f"cancelled: {cmd.describe()}  ({HELP})"
            return None
        if self._id_for is not None:  # typing a system id
            if ch.isdigit() and len(self._digits) < _MAX_ID_DIGITS:
                self._digits += ch
            elif ch in ("\r", "\n"):
                if not self._digits:
                    return None  # still waiting for the id
                self._confirm(OperatorCommand(self._id_for, int(self._digits)))
                self._id_for, self._digits = None, ""
                return None
            elif ch in ("\x7f", "\b"):
                self._digits = self._digits[:-1]
            else:
                self._id_for, self._digits = None, ""
                self.prompt = f"cancelled  ({HELP})"
                return None
            what = "land" if self._id_for == "land" else "send home"
            self.prompt = f"{what} vehicle: {self._digits}_  (system id, Enter; Esc cancels)"
            return None
        if ch in _SINGLE:
            self._confirm(OperatorCommand(_SINGLE[ch]))
        elif ch in _ONE_VEHICLE:
            self._id_for = _ONE_VEHICLE[ch]
            what = "land" if self._id_for == "land" else "send home"
            self.prompt = f"{what} vehicle: _  (system id, Enter; Esc cancels)"
        return None

    def _confirm(self, cmd: OperatorCommand) -> None:
        self._pending = cmd
        self.prompt = f"{cmd.describe()}? y to confirm, any other key cancels"


class KeyReader:
    """Reads the terminal ``fd`` key by key into ``keys``; confirmed commands go to
    ``commands`` (thread-safe) for the control loop. A context manager: cbreak mode on
    entry, the terminal as it was on exit."""

    POLL_S = 0.1  # how often the thread looks at the stop flag

    def __init__(self, fd: int, keys: KeyCommands) -> None:
        self.fd = fd
        self.keys = keys
        self.commands: queue.SimpleQueue[OperatorCommand] = queue.SimpleQueue()
        self._saved: list | None = None  # type: ignore[type-arg]
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> KeyReader:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)  # keys one by one, no echo; Ctrl-C still a SIGINT
        self._thread = threading.Thread(target=self._run, name="fly-keys", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2 * self.POLL_S)
        if self._saved is not None:
            with contextlib.suppress(termios.error):
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], self.POLL_S)
            if not ready:
                continue
            try:
                data = os.read(self.fd, 64)
            except OSError:
                return
            if not data:
                return  # the terminal went away
            for ch in data.decode("utf-8", "replace"):
                cmd = self.keys.feed(ch)
                if cmd is not None:
                    self.commands.put(cmd)
