"""Draw a run's figures on both cores: half of them in a forked child process.

Each figure is a job: the PNG path it writes and a function that draws and saves it. On Linux
the jobs are split between this process and one ``os.fork`` child (which inherits every array
and the loaded matplotlib, so nothing is pickled, and exits without running any cleanup of
ours); elsewhere, or for a single job, they run here in order. A child that fails or dies is
never a lost figure: its jobs run again here, so an error raises here as it would without the
child (`gcs_swarm.fly.write_outputs_safely` then keeps the summary and trajectory); nor is a
child that hangs (a lock some other thread held at the fork): it is killed after
CHILD_WAIT_S and its figures drawn here. The child writes nothing to the terminal.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

Job = tuple[Path, Callable[[], object]]
#: wall seconds the child may take after this process drew its own half (its half takes
#: about as long: ~1 s for the crop field's report)
CHILD_WAIT_S = 30.0
_POLL_S = 0.01


def _forkable() -> bool:
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def render(jobs: Sequence[Job]) -> list[Path]:
    """Run every job (in a child process and here when it helps); returns their paths in
    order once every one is written."""
    if len(jobs) < 2 or not _forkable():
        for _, draw in jobs:
            draw()
        return [path for path, _ in jobs]
    mine, theirs = list(jobs[0::2]), list(jobs[1::2])
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: draw its half, report by exit status only
        status = 1
        try:
            # fresh streams: the inherited ones' locks may be held by a thread of the parent
            sys.stdout = sys.stderr = open(os.devnull, "w")  # noqa: SIM115
            for _, draw in theirs:
                draw()
            status = 0
        finally:
            os._exit(status)
    try:
        for _, draw in mine:
            draw()
    finally:
        ok = _wait_child(pid, CHILD_WAIT_S)
    if not ok:  # the child failed or hung: its figures are drawn here (an error raises here)
        for _, draw in theirs:
            draw()
    return [path for path, _ in jobs]


def _wait_child(pid: int, timeout_s: float) -> bool:
    """True if child ``pid`` exits with status 0 within timeout_s wall seconds; else it is
    killed (if still running) and False."""
    deadline = time.monotonic() + timeout_s
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status) == 0
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return False
        time.sleep(_POLL_S)
