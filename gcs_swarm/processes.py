"""Child processes of a coordinator (the built-in simulator, the survey re-plan worker): what
runs in them first so that they neither outlive the coordinator nor react to the terminal's
signals themselves (the coordinator stops them, in its own order)."""

from __future__ import annotations

import contextlib
import ctypes
import signal
import sys

_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: signal.Signals = signal.SIGTERM) -> None:
    """Linux: ``sig`` to this process when its parent dies (even by SIGKILL), so no orphan
    keeps running; a no-op elsewhere. Safe between fork and exec."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, sig)


def worker_initializer() -> None:
    """First thing a worker process runs: ignore Ctrl-C and hang-up (a terminal sends them to
    the whole foreground process group; the coordinator handles them and shuts the worker
    down: no KeyboardInterrupt traceback in the live view) and die with the coordinator."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    die_with_parent()
