"""The live page's source in a `fly` run: the session as messages, and the operator's commands
into the session's command path.

`SessionFeed` reads what the terminal view reads (the session, the run's clock, the core's
link quality) and builds the page's messages with `state`; its commands go to the control
loop (`FlyApp.request`), which carries them out through ``session.operator_command`` on its
next tick, exactly as the terminal's keys: logged, acknowledged by the vehicle, in the tlog.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Hashable
from typing import Any

from gcs_swarm.coordinator.link_quality import LinkQuality
from gcs_swarm.coordinator.operator import CommandReply, OperatorCommand
from gcs_swarm.coordinator.session import CoordinatorSession

from . import state as page_state
from .coverage import LiveCoverage

#: wall seconds a command may wait for the control loop's tick before it is given up (and
#: taken back: it is never carried out later)
COMMAND_WAIT_WALL_S = 5.0

Submit = Callable[[OperatorCommand], "asyncio.Future[CommandReply]"]


class SessionFeed:
    """Messages of one session for the page. ``now_s``: the run's clock (mission s);
    ``wall_s``: wall seconds of a span of mission seconds (the clock's); ``submit``: queue
    a command for the control loop's next tick (None: a finished run, commands refused)."""

    def __init__(self, session: CoordinatorSession, now_s: Callable[[], float], *,
                 wall_s: Callable[[float], float] = lambda s: s,
                 link_quality: LinkQuality | None = None, submit: Submit | None = None) -> None:
        self.session = session
        self.now_s = now_s
        self.wall_s = wall_s
        self.link_quality = link_quality
        self.submit = submit
        self.coverage = LiveCoverage.for_mission(session.mission, session.loop.motion)
        self._cells_for: object = None  # the TickCommand the cached cells are of
        self._cells: list[dict[str, Any]] = []

    @property
    def finished(self) -> bool:
        """The run is over: nothing changes any more."""
        return self.session.finished

    def scene_key(self) -> Hashable:
        return page_state.scene_key(self.session)

    def scene(self) -> dict[str, Any]:
        return page_state.scene(self.session, self.coverage)

    def advance(self) -> None:
        """Take in the ticks logged since the last call (the covered ground): called while
        no page is open too, so that the first page to open does not hold up the control
        loop with the whole run's footprints at once."""
        s = self.session
        self.coverage.update(s.stats.rows, s.stats.yaw_changes)

    def state(self) -> dict[str, Any]:
        """The live state now; the covered ground first takes in the ticks logged since."""
        s = self.session
        self.advance()
        cmd = s.stats.last_command
        if cmd is not self._cells_for:  # the cells of a tick are computed once
            self._cells = page_state.cells_of(s, cmd) if cmd is not None else []
            self._cells_for = cmd
        return page_state.state(s, self.now_s(), link_quality=self.link_quality,
                                coverage=self.coverage, cells=self._cells)

    def coverage_message(self) -> dict[str, Any]:
        return {"type": "coverage", **self.coverage.covered_json()}

    async def command(self, cmd: OperatorCommand) -> CommandReply:
        """Carry ``cmd`` out on the control loop's next tick and return its reply; refused
        at once when the run is over, or after COMMAND_WAIT_WALL_S without a tick."""
        if self.submit is None or self.session.finished:
            return CommandReply(False, f"{cmd.describe()}: refused: the mission is over")
        fut = self.submit(cmd)
        try:
            return await asyncio.wait_for(asyncio.shield(fut), COMMAND_WAIT_WALL_S)
        except TimeoutError:
            fut.cancel()  # the loop skips a cancelled request: it never happens later
            return CommandReply(False, f"{cmd.describe()}: refused: the control loop did not "
                                f"take it within {COMMAND_WAIT_WALL_S:g} s")
