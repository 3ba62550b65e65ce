"""Turn a pydantic ValidationError into one MissionError in plain words, at the right line."""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Sequence
from typing import Any

from pydantic import ValidationError

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.yaml_lines import KeyPath, LineMap, dotted


def did_you_mean(word: str, choices: Sequence[str]) -> str | None:
    """The closest of ``choices`` to a mistyped ``word``, if any is close."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return close[0] if close else None


def describe(value: object) -> str:
    """Short description of a value the user wrote, for 'got ...' phrases."""
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a yes/no value)"
    if isinstance(value, str):
        return f"{value!r} (text)"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping"
    return f"{value!r}"


def _data_path(data: object, loc: Sequence[int | str], keep_last: bool) -> KeyPath:
    """The path through the user's data that ``loc`` denotes.

    pydantic inserts union tags (e.g. 'list', 'random') into locations; those are not keys of
    the file, so they are dropped. The last element of a 'missing' error is the absent key
    itself and is kept even though it is not in the data.
    """
    out: list[str | int] = []
    node = data
    for position, part in enumerate(loc):
        is_last = position == len(loc) - 1
        in_dict = isinstance(node, dict) and isinstance(part, str) and part in node
        in_list = isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        if in_dict or in_list:
            node = node[part]  # type: ignore[index]
            out.append(part)
        elif is_last and keep_last:
            out.append(part)
    return tuple(out)


_BOUND_KINDS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}
#: what a value out of its bounds most likely meant (the unit or the form the key takes),
#: for the values that look like that mistake: key -> (looks like it, hint)
UNIT_HINTS: dict[str, tuple[Callable[[float], bool], str]] = {
    "side_overlap": (lambda v: v > 1, "a fraction: 0.7 for 70 %"),
    "focal_length": (lambda v: v < 1, "millimetres: 8.8 for an 8.8 mm lens, not 0.0088"),
    "sensor_width": (lambda v: v < 1, "millimetres: 13.2 for a 1-inch sensor"),
}


def _hint(path: tuple[object, ...], kind: str, value: object) -> str | None:
    """`UNIT_HINTS`' hint for a bound error at ``path``, if the value looks like it."""
    if not path or kind not in _BOUND_KINDS or not isinstance(value, int | float):
        return None
    looks, hint = UNIT_HINTS.get(str(path[-1]), (None, ""))
    return hint if looks is not None and looks(float(value)) else None


def _bound_message(kind: str, ctx: dict[str, Any], value: object) -> str:
    symbol = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}[kind]
    key = {"greater_than": "gt", "greater_than_equal": "ge", "less_than": "lt",
           "less_than_equal": "le"}[kind]
    limit = ctx[key]
    limit_text = f"{limit:g}" if isinstance(limit, float) else str(limit)
    return f"must be {symbol} {limit_text}, got {describe(value)}"


def _message(kind: str, ctx: dict[str, Any], value: object, pydantic_msg: str) -> str:
    if kind == "missing":
        return "required key is missing"
    if kind == "unknown_key":
        suggestion = did_you_mean(ctx["key"], ctx["allowed"])
        if suggestion:
            return f"unknown key (did you mean {suggestion!r}?)"
        return f"unknown key (expected one of: {', '.join(ctx['allowed'])})"
    if kind == "extra_forbidden":
        return "unknown key"
    if kind in {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}:
        return _bound_message(kind, ctx, value)
    if kind in {"float_type", "float_parsing"}:
        return f"expected a number, got {describe(value)}"
    if kind in {"int_type", "int_parsing", "int_from_float"}:
        return f"expected a whole number, got {describe(value)}"
    if kind == "string_type":
        return f"expected text, got {describe(value)}"
    if kind == "list_type":
        return f"expected a list, got {describe(value)}"
    if kind in {"model_type", "dict_type", "model_attributes_type"}:
        return f"expected a mapping of keys, got {describe(value)}"
    if kind == "finite_number":
        return f"expected a finite number, got {describe(value)}"
    if kind == "literal_error":
        allowed = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        shown = repr(value) if isinstance(value, str) else describe(value)
        text = f"{shown} is not one of {', '.join(allowed)}"
        suggestion = did_you_mean(value, allowed) if isinstance(value, str) else None
        return f"{text} (did you mean {suggestion!r}?)" if suggestion else text
    if kind == "vector_length":
        names = {2: " [u, v]", 3: " [x, y, z]"}.get(int(ctx["expected"]), "")
        if "names" in ctx:
            names = f" {ctx['names']}"
        return f"expected {ctx['expected']} numbers{names}, got {ctx['actual']}"
    if kind in {"too_short", "too_long"}:
        bound = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        side = "at least" if kind == "too_short" else "at most"
        return f"expected {side} {bound} items, got {ctx.get('actual_length')}"
    if kind == "heading":
        return (f"expected a compass heading in degrees, 0 <= heading < 360 (0 = north, "
                f"90 = east), or 'auto'; got {describe(value)}")
    if kind in {"positions_form", "boundary_form"}:
        return f"{pydantic_msg}, got {describe(value)}"
    return pydantic_msg  # anything unforeseen still reads as pydantic's own sentence


def mission_error_from_validation(
    exc: ValidationError, data: object, lines: LineMap, file: str
) -> MissionError:
    """The first problem in file order, as ``file:line: key.path: message``."""
    found: list[tuple[int, int, MissionError]] = []
    for order, err in enumerate(exc.errors(include_url=False)):
        kind = str(err["type"])
        ctx: dict[str, Any] = dict(err.get("ctx") or {})
        path = _data_path(data, err["loc"], keep_last=kind == "missing")
        if kind == "unknown_key":
            path = (*path, str(ctx["key"]))
        line = lines.line_of(path)
        message = _message(kind, ctx, err.get("input"), str(err["msg"]))
        hint = _hint(path, kind, err.get("input"))
        if hint is not None:
            message = f"{message} ({hint})"
        found.append((line or 0, order, MissionError(file, line, dotted(path), message)))
    found.sort(key=lambda item: (item[0], item[1]))
    return found[0][2]
