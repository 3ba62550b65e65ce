"""The terminal view of a `fly` run (rich): phase, task progress, one row per vehicle (mode,
armed, battery, link age, distance to its centroid, warnings) and the mission log.

On a terminal it is a `rich.live.Live` display refreshed by the app; otherwise (pipes, CI
logs) each new mission event is printed as one line. A quiet console prints nothing.
"""

from __future__ import annotations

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

    def __enter__(self) -> FlyView:
        if self._use_live:
            self._live = Live(self.render(), console=self.console, refresh_per_second=4,
                              transient=False)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.update(self.render())
            self._live.__exit__(None, None, None)
            self._live = None
        self._print_new_events()

    def say(self, text: str) -> None:
        """One line outside the live display."""
        self.console.print(escape(text), highlight=False)

    def refresh(self) -> None:
        """Redraw (terminal) or print the new events (plain output)."""
        if self._live is not None:
            self._live.update(self.render())
        else:
            self._print_new_events()

    def _print_new_events(self) -> None:
        events = self.session.phases.events
        for e in events[self._printed:]:
            style = {"warning": "yellow", "error": "red"}.get(e.level, "")
            self.console.print(Text(f"{e.t_s:8.2f} s  {e.phase.value:<9} {e.text}", style))
        self._printed = len(events)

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
