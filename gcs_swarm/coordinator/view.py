"""The terminal view of a `fly` run (rich): phase, task progress, one row per vehicle (mode,
armed, battery, link age, distance to its centroid, warnings) and the mission log.

On a terminal it is a `rich.live.Live` display refreshed by the app; otherwise (pipes, CI
logs) each new mission event is printed as one line. A quiet console prints nothing.

The terminal never holds up the control loop: a terminal that stops reading (Ctrl-S, a hung
terminal, ``fly ... | less``) blocks writes to it, and a blocked control loop is every vehicle
in its offboard-loss failsafe. So the app's thread only renders (``refresh``); the writes
happen on other threads (rich's refresh thread for the live display, a line writer otherwise,
whose bounded queue drops lines rather than wait), and leaving the view waits for them at most
EXIT_WAIT_S.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.markup import escape
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from .phases import Phase
from .session import CoordinatorSession

LOG_LINES = 6
LINE_QUEUE = 1000  # event lines waiting for the terminal before new ones are dropped
EXIT_WAIT_S = 2.0  # wall seconds leaving the view waits for a terminal that does not read


class FlyView:
    """Shows a session; ``refresh()`` is cheap enough to call a few times a second."""

    def __init__(self, session: CoordinatorSession, now_s: Callable[[], float],
                 console: Console, *, live: bool = True) -> None:
        self.session = session
        self.now_s = now_s
        self.console = console
        self._live: Live | None = None
        self._use_live = live and console.is_terminal and not console.quiet
        self._printed = 0
        self._frame: RenderableType = Text("")  # the latest render, drawn by rich's thread
        self._lines: queue.Queue[Text | None] = queue.Queue(maxsize=LINE_QUEUE)
        self._dropped = 0
        self._writer: threading.Thread | None = None

    def __enter__(self) -> FlyView:
        self._writer = threading.Thread(target=self._write_lines, name="fly-view-lines",
                                        daemon=True)
        self._writer.start()
        if self._use_live:
            self._frame = self.render()
            self._live = Live(console=self.console, refresh_per_second=4, transient=False,
                              get_renderable=lambda: self._frame)
            self._live.start(refresh=True)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._frame = self.render()
            _bounded(self._live.stop)
            self._live = None
        self._queue_new_events()
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                self._lines.put(None, timeout=EXIT_WAIT_S)
            except queue.Full:
                return  # the terminal does not read: leave the lines to the daemon thread
            writer.join(EXIT_WAIT_S)

    def say(self, text: str) -> None:
        """One line outside the live display."""
        self.console.print(escape(text), highlight=False)

    def refresh(self) -> None:
        """Redraw (terminal) or print the new events (plain output); never waits for the
        terminal (module docstring)."""
        if self._live is not None:
            self._frame = self.render()
        else:
            self._queue_new_events()

    def _queue_new_events(self) -> None:
        events = self.session.phases.events
        for e in events[self._printed:]:
            style = {"warning": "yellow", "error": "red"}.get(e.level, "")
            line = Text(f"{e.t_s:8.2f} s  {e.phase.value:<9} {e.text}", style)
            if self._writer is None:  # outside ``with``: print here
                self.console.print(line)
                continue
            try:
                self._lines.put_nowait(line)
            except queue.Full:
                self._dropped += 1
        self._printed = len(events)

    def _write_lines(self) -> None:
        """The line writer thread: prints queued lines until the None sentinel."""
        shown_dropped = 0
        while (line := self._lines.get()) is not None:
            if self._dropped > shown_dropped:
                self.console.print(Text(f"({self._dropped - shown_dropped} event lines not "
                                        "shown: the terminal was not reading; fly.log has "
                                        "them)", "yellow"))
                shown_dropped = self._dropped
            self.console.print(line)
        if self._dropped > shown_dropped:
            self.console.print(Text(f"({self._dropped - shown_dropped} event lines not shown: "
                                    "the terminal was not reading; fly.log has them)", "yellow"))

    def render(self) -> RenderableType:
        """The whole display for the current state."""
        s, now = self.session, self.now_s()
        ph = s.phases
        frac, length_s = 0.0, ph.task_length_s
        if ph.phase is Phase.RUN or ph.completed:
            frac = min(1.0, ph.task_time_s(now) / length_s) if not ph.completed else 1.0
        head = Text.assemble((f"{s.mission.name}  ", "bold"), ("phase ", ""),
                             (ph.phase.value.upper(), "bold cyan"),
                             f"   mission time {now:7.1f} s   task {ph.task_time_s(now):6.1f}"
                             f" / {length_s:.0f} s")
        bar = ProgressBar(total=1.0, completed=frac, width=60)
        return Group(head, bar, self._table(now), self._log())

    def _table(self, now: float) -> Table:
        s = self.session
        t = Table(box=None, pad_edge=False, header_style="bold")
        for col in ("id", "mode", "armed", "battery", "link age", "to centroid", "warnings"):
            t.add_column(col)
        dist: dict[int, float] = {}
        cmd = s.stats.last_command
        if cmd is not None:
            d = np.linalg.norm(cmd.centroid_m - cmd.pos_m, axis=1)
            dist = {sid: float(d[k]) for k, sid in enumerate(cmd.sys_ids)}
        for sid in sorted(s.fleet.vehicles):
            v = s.fleet.vehicles[sid]
            plan = s.phases.plans.get(sid)
            pct = v.battery.remaining_pct
            age = v.link_age_s(now)
            warn = "" if plan is None or plan.dropped is None else plan.dropped
            t.add_row(str(sid), v.mode.value, "yes" if v.armed else "no",
                      "?" if pct is None else f"{pct:.0f} %",
                      f"{age:.1f} s" if np.isfinite(age) else "-",
                      f"{dist[sid]:.2f} m" if sid in dist else "-",
                      Text(warn, "yellow"))
        return t

    def _log(self) -> Text:
        events = self.session.phases.events[-LOG_LINES:]
        return Text("\n".join(f"{e.t_s:8.2f} s  {e.text}" for e in events), "dim")

    def final(self, summary: dict[str, Any], out: Path) -> None:
        """The closing line: outcome and headline numbers."""
        def num(key: str, fmt: str) -> str:
            v = summary.get(key)
            return "-" if v is None else format(v, fmt)

        state = "completed" if summary.get("completed") else "NOT completed"
        self.console.print(
            f"{summary['mission']}: {state} — task {num('duration_s', '.1f')} s, coverage "
            f"{num('coverage_fraction', '.3f')}, min separation {num('min_separation_m', '.2f')}"
            f" m, max speed {num('max_speed_mps', '.2f')} m/s, lost "
            f"{summary.get('vehicles_lost')}; outputs in {out}", highlight=False)


def _bounded(fn: Callable[[], None], timeout_s: float = EXIT_WAIT_S) -> None:
    """Run ``fn`` (terminal output) on a daemon thread; wait at most ``timeout_s``."""
    t = threading.Thread(target=fn, name="fly-view-exit", daemon=True)
    t.start()
    t.join(timeout_s)
