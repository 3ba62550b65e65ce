"""fly's terminal view at the size of a small terminal (80 x 24): one header line, a progress
bar that ends at 100 %, rows that fit (columns dropped by priority, rows beyond the height
summed up), and the mission log once at the end, as a VT100 terminal (pyte) shows it."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import pyte
import pytest
from fake_px4 import FakePx4, run_session, spawn_origin
from rich.console import Console
from test_session_fake_px4 import ORIGIN, _mission

from gcs_swarm.coordinator.keys import HELP, KeyCommands
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.coordinator.view import COLUMN_PRIORITY, LOG_LINES, FlyView

N_VEHICLES = 20  # more rows than 24 lines hold beside the header, bar and log
LONG_NAME = "north field, second sortie after the battery swap, with the new camera"


class _InRun(Exception):
    pass


@pytest.fixture(scope="module")
def flown() -> tuple[CoordinatorSession, float]:
    """20 fake PX4s flown on virtual time until the task has run 3 s (the session and that
    mission time); vehicle 17 dropped."""
    mission, start = _mission(N_VEHICLES)
    mission = dataclasses.replace(mission, name=LONG_NAME)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p)) for i, p in enumerate(start)]
    s = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    stopped_at: list[float] = []

    def stop_in_run(t: float) -> None:
        if s.phases.phase is Phase.RUN and s.phases.task_time_s(t) >= 3.0:
            stopped_at.append(t)
            raise _InRun

    with pytest.raises(_InRun):
        run_session(s, vehicles, 300.0, stop_in_run)
    s.phases.plans[17].dropped = "lost: no heartbeat for 3.0 s"
    return s, stopped_at[0]


def _lines(view: FlyView, width: int, height: int, **kw) -> list[str]:
    console = Console(width=width, height=height, record=True, file=io.StringIO(),
                      force_terminal=True, color_system=None)
    view.console = console
    console.print(view.render(**kw))
    return console.export_text().rstrip("\n").split("\n")


def test_the_view_fits_80_by_24_with_one_header_line(flown) -> None:
    session, now = flown
    view = FlyView(session, lambda: now, Console(), live=False)
    lines = _lines(view, 80, 24)
    assert len(lines) <= 24 and max(map(len, lines)) <= 80
    head = lines[0]
    assert head.startswith(LONG_NAME[:20]) and "…" in head  # the name gives way, not the rest
    assert "RUN" in head and "task 3.0/20 s" in head
    assert lines[1].rstrip().endswith("15 %")  # the bar's own percentage: 3 s of 20
    assert lines[2].split()[:2] == ["id", "mode"]  # the table's header on a line of its own
    # the dropped vehicle first, then by id; the rows that do not fit are counted
    assert lines[3].split()[0] == "17" and "lost" in lines[3]
    rows = len(lines) - 4 - LOG_LINES  # header, bar, table header, the "more" line, log
    assert f"and {N_VEHICLES - rows} more vehicles" in lines[3 + rows]
    last = session.phases.events[-1]
    assert lines[-1].startswith(f"{last.t_s:8.2f} s  {last.text}"[:79])  # cut, not wrapped


def test_narrow_terminals_drop_columns_by_priority(flown) -> None:
    session, now = flown
    view = FlyView(session, lambda: now, Console(), live=False)
    rank = {c.replace(" ", "_"): p for c, p in COLUMN_PRIORITY.items()}
    kept = {}
    for width in (100, 60, 40, 24):
        lines = _lines(view, width, 24)
        assert max(map(len, lines)) <= width
        header = lines[2].replace("link age", "link_age").replace("to centroid", "to_centroid")
        kept[width] = set(header.split())
    assert kept[100] == set(rank)
    for wide, narrow in ((100, 60), (60, 40), (40, 24)):
        gone = kept[wide] - kept[narrow]
        assert kept[narrow] <= kept[wide]
        if gone:  # what goes is always of lower priority than what stays
            assert min(rank[c] for c in gone) > max(rank[c] for c in kept[narrow])
    assert kept[60] != kept[100] and {"id", "mode"} <= kept[24]


def test_a_task_running_over_its_length_ends_the_bar_at_100_percent(flown) -> None:
    session, now = flown
    late = now + 100.0  # a survey still flying after its planned length
    view = FlyView(session, lambda: late, Console(), live=False)
    lines = _lines(view, 80, 24)
    assert "task 20.0/20 s" in lines[0]
    assert lines[1].rstrip().endswith("100 %")


def test_the_live_view_leaves_the_whole_log_once_on_the_terminal(flown) -> None:
    """A terminal of 80 x 24 with scrollback (pyte): after the view ends, each mission event
    is on it exactly once (the live frames showed the last few; the final frame does not
    repeat them) and no line was wrapped."""
    out = io.StringIO()
    console = Console(file=out, width=80, height=24, force_terminal=True, color_system=None)
    session, now = flown
    with FlyView(session, lambda: now, console, live=True) as view:
        for _ in range(3):
            view.refresh()
    screen = pyte.HistoryScreen(80, 24, history=10_000)
    pyte.Stream(screen).feed(out.getvalue().replace("\n", "\r\n"))
    shown = ["".join(ch.data for _, ch in sorted(row.items())) for row in screen.history.top]
    shown += screen.display
    events = session.phases.events
    assert len(events) > LOG_LINES
    for e in events:  # in any form: the log's line or the live frame's
        stamp, text = f"{e.t_s:8.2f} s", e.text[:30]
        assert sum(stamp in line and text in line for line in shown) == 1, e


def test_plain_output_prints_each_event_once_on_one_line(flown) -> None:
    """Piped (CI logs, ``| tee``): one line per event, as long as it is (rich would wrap it at
    80 columns mid-phrase), each once."""
    session, now = flown
    out = io.StringIO()
    console = Console(file=out, width=80, force_terminal=False)
    with FlyView(session, lambda: now, console, live=True) as view:  # not a terminal: lines
        view.refresh()
    lines = out.getvalue().splitlines()
    events = session.phases.events
    assert len(lines) == len(events)
    for line, e in zip(lines, events, strict=True):
        assert line == f"{e.t_s:8.2f} s  {e.phase.value:<9} {e.text}"
    assert max(map(len, lines)) > 80  # the test has long lines to wrap


def test_the_keys_prompt_is_the_last_line_and_the_view_still_fits(flown) -> None:
    session, now = flown
    view = FlyView(session, lambda: now, Console(), live=False)
    view.keys = KeyCommands()
    lines = _lines(view, 80, 24)
    assert len(lines) <= 24 and max(map(len, lines)) <= 80
    assert lines[-1].rstrip() == HELP
    view.keys.feed("L")
    assert _lines(view, 80, 24)[-1].rstrip() == (
        "land every vehicle (ends the mission)? y to confirm, any other key cancels")


def test_the_closing_lines_flag_a_separation_below_d_c(flown) -> None:
    session, now = flown
    out = io.StringIO()
    view = FlyView(session, lambda: now, Console(file=out, width=80), live=False)
    summary = {"mission": "m", "completed": True, "duration_s": 20.0, "coverage_fraction": 1.0,
               "min_separation_m": 0.31, "max_speed_mps": 2.0, "vehicles_lost": [],
               "separation_below_d_c": True}
    view.final(summary, Path("out"))
    d_c = session.mission.control.repulsion_distance_m
    assert out.getvalue().splitlines()[-1] == (
        f"warning: the closest two vehicles came 0.310 m apart, below d_c = {d_c:g} m "
        "(summary.json: separation_below_d_c)")
    out.seek(0)
    out.truncate(0)
    view.final({**summary, "min_separation_m": 0.9, "separation_below_d_c": False}, Path("out"))
    assert "warning" not in out.getvalue()
