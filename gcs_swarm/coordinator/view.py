"""The terminal view of a `fly` run (rich): phase, task progress, one row per vehicle (mode,
armed, battery, link age, packets lost, distance to its centroid, warnings) and the mission
log.

It fits the terminal, down to 80 x 24: one header line, a progress bar that ends at 100 %,
vehicle columns dropped by priority when the rows would not fit (`COLUMN_PRIORITY`), rows
beyond the height summed up in one line (vehicles with warnings first), log lines cut at the
edge rather than wrapped. The mission log is printed once, when the view ends (the live
display's last frame leaves it out).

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

from .keys import KeyCommands
from .link_quality import LinkQuality
from .phases import Phase
from .session import CoordinatorSession

LOG_LINES = 6
#: vehicle columns, in display order, with the priority to keep each (0: kept longest)
COLUMN_PRIORITY = {"id": 0, "mode": 1, "armed": 6, "battery": 2, "link age": 3,
                   "loss": 4, "to centroid": 7, "warnings": 5}
COLUMN_GAP = 2  # spaces between table columns
WARNINGS_MIN_WIDTH = 12  # the warnings column takes the rest of the line, at least this
#: lines of the display besides the vehicle rows: header, progress bar, table header, the
#: "more vehicles" line and the log
FIXED_LINES = 4 + LOG_LINES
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
        #: the keyboard's operator commands (`keys`), when the terminal has them: their
        #: prompt is the display's last line
        self.keys: KeyCommands | None = None
        #: packets lost from each vehicle (the core's), for the loss column
        self.link_quality: LinkQuality | None = None

    @property
    def live(self) -> bool:
        """The view redraws in place on a terminal (not lines into a pipe)."""
        return self._use_live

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
            self._frame = self.render(with_log=False)  # the log follows once, in full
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
                self.console.print(line, soft_wrap=True)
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
                                        "them)", "yellow"), soft_wrap=True)
                shown_dropped = self._dropped
            self.console.print(line, soft_wrap=True)  # the terminal wraps, not rich at 80
        if self._dropped > shown_dropped:
            self.console.print(Text(f"({self._dropped - shown_dropped} event lines not shown: "
                                    "the terminal was not reading; fly.log has them)", "yellow"))

    def render(self, *, with_log: bool = True) -> RenderableType:
        """The whole display for the current state, fitted to the console's size."""
        s, now = self.session, self.now_s()
        ph = s.phases
        width, height = self.console.width, self.console.height
        length_s = ph.task_length_s
        task_s = min(ph.task_time_s(now), length_s)  # a task that runs over still ends at 100 %
        frac = 1.0 if ph.completed else (
            min(1.0, task_s / length_s) if ph.phase is Phase.RUN and length_s > 0 else 0.0)
        tail = (f"  {ph.phase.value.upper()}  mission {now:.1f} s  task {task_s:.1f}/"
                f"{length_s:.0f} s")
        name = _cut(s.mission.name, max(width - len(tail), 8))
        head = Text.assemble((name, "bold"), (tail, "bold cyan"), no_wrap=True,
                             overflow="ellipsis")
        pct = f" {100.0 * frac:3.0f} %"
        bar = Table.grid()
        bar.add_row(ProgressBar(total=1.0, completed=frac, width=max(width - len(pct), 10)),
                    Text(pct, no_wrap=True))
        prompt = self.keys.prompt if self.keys is not None and with_log else None
        rows = max(height - FIXED_LINES - (prompt is not None), 1) if with_log else max(
            height - 4, 1)
        parts: list[RenderableType] = [head, bar, *self._table(now, width, rows)]
        if with_log:
            parts.append(self._log())
        if prompt is not None:
            parts.append(Text(prompt, "bold", no_wrap=True, overflow="ellipsis"))
        return Group(*parts)

    def _table(self, now: float, width: int, max_rows: int) -> list[RenderableType]:
        """The vehicle table (columns that fit ``width``, at most ``max_rows`` rows) and, if
        rows were left out, the line that says how many."""
        s = self.session
        dist: dict[int, float] = {}
        cmd = s.stats.last_command
        if cmd is not None:
            d = np.linalg.norm(cmd.centroid_m - cmd.pos_m, axis=1)
            dist = {sid: float(d[k]) for k, sid in enumerate(cmd.sys_ids)}
        cells: list[dict[str, str]] = []
        quality = self.link_quality
        for sid in sorted(s.fleet.vehicles):
            v = s.fleet.vehicles[sid]
            plan = s.phases.plans.get(sid)
            pct = v.battery.remaining_pct
            age = v.link_age_s(now)
            cells.append({
                "id": str(sid), "mode": v.mode.value, "armed": "yes" if v.armed else "no",
                "battery": "?" if pct is None else f"{pct:.0f} %",
                "link age": f"{age:.1f} s" if np.isfinite(age) else "-",
                "loss": "-" if quality is None else
                        f"{100.0 * quality.of(sid).loss_fraction:.0f} %",
                "to centroid": f"{dist[sid]:.2f} m" if sid in dist else "-",
                "warnings": "" if plan is None or plan.dropped is None else plan.dropped})
        cells.sort(key=lambda c: c["warnings"] == "")  # warnings first (stable: by id)
        shown, hidden = cells[:max_rows], len(cells) - max_rows
        if hidden > 0:  # the summary line takes a row's place
            shown, hidden = cells[:max_rows - 1], hidden + 1
        columns = _fitting_columns(shown, width)
        t = Table(box=None, pad_edge=False, padding=(0, COLUMN_GAP // 2),
                  header_style="bold", show_edge=False)
        for col, w in columns.items():
            t.add_column(col, width=w, no_wrap=True, overflow="ellipsis")
        for c in shown:
            t.add_row(*(Text(c[col], "yellow") if col == "warnings" else c[col]
                        for col in columns))
        out: list[RenderableType] = [t]
        if hidden > 0:
            out.append(Text(f"... and {hidden} more vehicles (fly.log and summary.json "
                            "have them)", "dim", no_wrap=True, overflow="ellipsis"))
        return out

    def _log(self) -> Group:
        events = self.session.phases.events[-LOG_LINES:]
        return Group(*(Text(f"{e.t_s:8.2f} s  {e.text}", "dim", no_wrap=True,
                            overflow="ellipsis") for e in events))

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
        if summary.get("separation_below_d_c"):
            d_c = self.session.mission.control.repulsion_distance_m
            self.console.print(
                f"[yellow]warning:[/yellow] the closest two vehicles came "
                f"{num('min_separation_m', '.3f')} m apart, below d_c = {d_c:g} m "
                "(summary.json: separation_below_d_c)", highlight=False, soft_wrap=True)


def _fitting_columns(rows: list[dict[str, str]], width: int) -> dict[str, int]:
    """Column name -> width, in display order: the columns of highest priority whose cells
    fit ``width`` with COLUMN_GAP between them; the warnings column, if kept, takes what is
    left of the line (at least WARNINGS_MIN_WIDTH)."""
    need = {col: max([len(col), *(len(r[col]) for r in rows)]) for col in COLUMN_PRIORITY}
    need["warnings"] = min(need["warnings"], WARNINGS_MIN_WIDTH)
    kept = sorted(COLUMN_PRIORITY, key=COLUMN_PRIORITY.__getitem__)
    while len(kept) > 1 and sum(need[c] for c in kept) + COLUMN_GAP * (len(kept) - 1) > width:
        kept.pop()
    cols = {c: need[c] for c in COLUMN_PRIORITY if c in kept}  # display order
    if "warnings" in cols:
        rest = width - sum(cols.values()) - COLUMN_GAP * (len(cols) - 1)
        cols["warnings"] += max(rest, 0)
    elif len(cols) == 1:
        cols = {c: min(w, width) for c, w in cols.items()}
    return cols


def _cut(text: str, width: int) -> str:
    """``text`` within ``width`` characters (an ellipsis marks a cut)."""
    return text if len(text) <= width else text[: max(width - 1, 0)] + "…"


def _bounded(fn: Callable[[], None], timeout_s: float = EXIT_WAIT_S) -> None:
    """Run ``fn`` (terminal output) on a daemon thread; wait at most ``timeout_s``."""
    t = threading.Thread(target=fn, name="fly-view-exit", daemon=True)
    t.start()
    t.join(timeout_s)
