"""Errors and warnings located in one mission file (file, line, dotted key path)."""

from __future__ import annotations

from dataclasses import dataclass, field

from gcs_swarm.errors import MissionError, located
from gcs_swarm.mission.yaml_lines import KeyPath, LineMap, dotted


def num(value: float) -> str:
    """A number as the user would read it back: 4.0, 2.6, 20."""
    return str(value) if isinstance(value, int) else repr(float(value))


@dataclass(frozen=True)
class MissionWarning:
    """Something legal but probably unwise in a mission (e.g. a survey longer than a battery).

    Printed like a MissionError: ``file:line: key.path: message``.
    """

    file: str
    line: int | None
    key_path: str
    message: str

    def __str__(self) -> str:
        return located(self.file, self.line, self.key_path, self.message)


@dataclass(frozen=True)
class Where:
    """Builds MissionErrors and collects MissionWarnings located in one file."""

    file: str
    lines: LineMap
    warnings: list[MissionWarning] = field(default_factory=list)

    def error(self, path: KeyPath, message: str) -> MissionError:
        """An error at the line of ``path`` (or its nearest ancestor), naming ``path``."""
        return MissionError(self.file, self.lines.line_of(path), dotted(path), message)

    def error_at(self, line_path: KeyPath, key_path: KeyPath, message: str) -> MissionError:
        """An error naming ``key_path`` at the line of ``line_path`` (e.g. one vertex)."""
        return MissionError(self.file, self.lines.line_of(line_path), dotted(key_path), message)

    def warn(self, path: KeyPath, message: str) -> None:
        """Record a warning at the line of ``path``."""
        self.warnings.append(
            MissionWarning(self.file, self.lines.line_of(path), dotted(path), message)
        )
