"""User-facing errors. Each one is printed as a single clear line and maps to an exit code."""

from __future__ import annotations

from dataclasses import dataclass


class GeometryError(ValueError):
    """Invalid geometric input: a non-planar, repeated-vertex or self-intersecting region."""


def located(file: str, line: int | None, key_path: str, message: str) -> str:
    """``file:line: key.path: message`` (the line and key are left out when unknown)."""
    where = f"{file}:{line}" if line is not None else file
    key = f" {key_path}:" if key_path else ""
    return f"{where}:{key} {message}"


@dataclass
class MissionError(ValueError):
    """A mission file problem, located by file, line and dotted key path.

    Printed as ``file:line: key.path: message`` (the line is omitted when unknown).
    """

    file: str
    line: int | None
    key_path: str
    message: str

    def __str__(self) -> str:
        return located(self.file, self.line, self.key_path, self.message)


class UsageError(ValueError):
    """Bad command-line arguments (exit code 2)."""


EXIT_COMPLETED = 0
EXIT_NOT_COMPLETED = 1
EXIT_BAD_INPUT = 2
