"""``fly.log`` in a run's output directory: the mission events as they happen, task progress,
the simulator's process, the stop, and every contained fault with its traceback (records of
the ``gcs_swarm`` logger; nothing of it goes to the terminal)."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Protocol

LOGGER_NAME = "gcs_swarm"
log = logging.getLogger(f"{LOGGER_NAME}.fly")
#: task seconds between two progress lines
PROGRESS_EVERY_S = 10.0


class _Event(Protocol):
    """A mission event (`gcs_swarm.coordinator.phases.Event`)."""

    @property
    def t_s(self) -> float: ...
    @property
    def level(self) -> str: ...
    @property
    def text(self) -> str: ...
    @property
    def phase(self) -> object: ...


_LEVELS = {"info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}


class RunLog:
    """``with RunLog(out / "fly.log"):`` sends the ``gcs_swarm`` logger's records (INFO and
    up) to that file only, for the duration."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._handler: logging.FileHandler | None = None
        self._saved: tuple[int, bool] = (logging.NOTSET, True)
        self._events_logged = 0
        self._progress_s = 0.0

    def __enter__(self) -> RunLog:
        self._handler = logging.FileHandler(self.path, mode="w", encoding="utf-8")
        self._handler.setFormatter(logging.Formatter(
            "%(asctime)s %(levelname)-7s %(name)s: %(message)s"))
        root = logging.getLogger(LOGGER_NAME)
        self._saved = (root.level, root.propagate)
        root.addHandler(self._handler)
        root.setLevel(logging.INFO)
        root.propagate = False  # not to the terminal (nor to Python's last-resort stderr)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc is not None and not isinstance(exc, (KeyboardInterrupt, SystemExit)):
            log.error("fly failed", exc_info=exc)
        root = logging.getLogger(LOGGER_NAME)
        if self._handler is not None:
            root.removeHandler(self._handler)
            self._handler.close()
            self._handler = None
        root.setLevel(self._saved[0])
        root.propagate = self._saved[1]

    def events(self, events: Sequence[_Event]) -> None:
        """Log the mission events not logged yet (call as often as convenient)."""
        for e in events[self._events_logged:]:
            log.log(_LEVELS.get(e.level, logging.INFO), "%8.2f s  %-9s %s", e.t_s,
                    getattr(e.phase, "value", e.phase), e.text)
        self._events_logged = len(events)

    def progress(self, task_s: float, text: str) -> None:
        """A progress line each time the task clock passes a multiple of PROGRESS_EVERY_S."""
        if task_s >= self._progress_s + PROGRESS_EVERY_S:
            self._progress_s = task_s - task_s % PROGRESS_EVERY_S
            log.info("task %.1f s: %s", task_s, text)
