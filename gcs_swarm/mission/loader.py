"""Load a mission file: read, parse with line numbers, validate, build the domain objects."""

from __future__ import annotations

import os
import stat

from pydantic import ValidationError

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.domain import Mission
from gcs_swarm.mission.located import MissionWarning
from gcs_swarm.mission.rules import build_mission
from gcs_swarm.mission.schema import MissionDoc
from gcs_swarm.mission.schema_errors import describe, mission_error_from_validation
from gcs_swarm.mission.yaml_lines import parse_yaml_with_lines

_MAX_FILE_BYTES = 10_000_000  # a mission is a page of YAML; refuse to parse a disk image


def _read_text(file: str) -> str:
    try:
        kind = os.stat(file).st_mode
    except FileNotFoundError:
        raise MissionError(file, None, "", "file not found") from None
    except OSError as exc:
        raise MissionError(file, None, "", f"cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(kind):
        raise MissionError(file, None, "", "is a directory, not a mission file")
    if not stat.S_ISREG(kind):  # a FIFO or a device would hang the read or never end
        raise MissionError(file, None, "", f"is {_file_kind(kind)}, not a regular file: give the "
                           "mission file itself")
    try:
        with open(file, "rb") as handle:
            raw = handle.read(_MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise MissionError(file, None, "", "file not found") from None
    except IsADirectoryError:
        raise MissionError(file, None, "", "is a directory, not a mission file") from None
    except OSError as exc:
        raise MissionError(file, None, "", f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > _MAX_FILE_BYTES:
        raise MissionError(file, None, "", "file is too large for a mission (> 10 MB)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise MissionError(file, line, "", "not UTF-8 text") from None


def _file_kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


__all__ = ["MissionWarning", "load_mission", "load_mission_with_warnings"]


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """Parse, validate, and build the domain objects of the mission file at ``path``.

    Raises gcs_swarm.errors.MissionError (file, line, key_path, message) for every user
    mistake: unreadable file, YAML syntax errors, duplicate or unknown keys, wrong types,
    out-of-range values and cross-field rules. The file is named in messages as given.
    Survey boundary files are read relative to the mission file's directory.
    """
    return load_mission_with_warnings(path)[0]


def load_mission_with_warnings(
    path: str | os.PathLike[str],
) -> tuple[Mission, list[MissionWarning]]:
    """As ``load_mission``, plus the warnings (legal but unwise settings, e.g. a survey that
    outlasts a battery), each located like a MissionError; ``gcs-swarm check`` prints them."""
    file = os.fspath(path)
    text = _read_text(file)
    data, lines = parse_yaml_with_lines(text, file)
    if data is None:
        raise MissionError(file, None, "", "the file is empty: expected a mapping of mission keys")
    if not isinstance(data, dict):
        raise MissionError(
            file, lines.line_of(()), "", f"expected a mapping of mission keys, got {describe(data)}"
        )
    try:
        doc = MissionDoc.model_validate(data)
    except ValidationError as exc:
        raise mission_error_from_validation(exc, data, lines, file) from None
    warnings: list[MissionWarning] = []
    mission = build_mission(doc, file, lines, warnings)
    return mission, warnings
