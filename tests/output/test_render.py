"""`gcs_swarm.output.render`: figures drawn in two processes, none lost when the child fails
or hangs. Jobs here write their process id instead of a PNG (what is tested is who drew)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from gcs_swarm.output import render as render_mod
from gcs_swarm.output.render import render

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")


def _job(path: Path, child_does: str = "draw") -> tuple[Path, object]:
    parent = os.getpid()

    def draw() -> Path:
        if os.getpid() != parent:
            if child_does == "fail":
                raise RuntimeError("a figure that fails in the child")
            if child_does == "hang":
                time.sleep(3600)
        path.write_text(str(os.getpid()))
        return path

    return path, draw


def test_every_figure_is_written_half_of_them_by_a_child(tmp_path: Path) -> None:
    jobs = [_job(tmp_path / f"f{k}.png") for k in range(5)]
    assert render(jobs) == [p for p, _ in jobs]  # type: ignore[arg-type]
    writers = {int(p.read_text()) for p, _ in jobs}
    assert os.getpid() in writers and len(writers) == 2  # this process and one child


def test_a_child_that_fails_leaves_its_figures_to_this_process(tmp_path: Path) -> None:
    jobs = [_job(tmp_path / f"f{k}.png", child_does="fail") for k in range(4)]
    render(jobs)  # type: ignore[arg-type]
    assert {int(p.read_text()) for p, _ in jobs} == {os.getpid()}


def test_a_child_that_hangs_is_killed_and_its_figures_drawn_here(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(render_mod, "CHILD_WAIT_S", 0.5)
    jobs = [_job(tmp_path / f"f{k}.png", child_does="hang") for k in range(4)]
    start = time.monotonic()
    render(jobs)  # type: ignore[arg-type]
    assert time.monotonic() - start < 10.0  # the wait is bounded (0.5 s here), not 3600 s
    assert {int(p.read_text()) for p, _ in jobs} == {os.getpid()}


def test_an_error_in_this_process_still_raises(tmp_path: Path) -> None:
    def broken() -> Path:
        raise ValueError("plotting bug")

    with pytest.raises(ValueError, match="plotting bug"):
        render([(tmp_path / "a.png", broken), _job(tmp_path / "b.png")])  # type: ignore[list-item]
