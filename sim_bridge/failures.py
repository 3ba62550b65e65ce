"""``--fail`` specs: ``SYSID:KIND[=VALUE]@TIME[s]``, e.g. ``3:kill@21s``,
``2:link-loss=30%@10s``, ``2:link-delay=0.2s@10s``, ``2:link-cut@10s``, ``2:link-ok@40s``,
``4:battery=10%@30s``.

SYSID is the MAVLink system id (instance + ``--sysid-base``, 1 by default), TIME simulation
seconds. Fractions may be given as percent (``30%``) or as 0..1 (``0.3``); delays in seconds
with an optional ``s``. The result
is the autopilot's own ``Failure`` type, so the CLI and MAV_CMD_INJECT_FAILURE end up in the same
``Autopilot.inject``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from sim_bridge.autopilot.failures import Failure, FailureKind, FailureSpecError

_SPEC = re.compile(
    r"^\s*(?P<sysid>\d+)\s*:\s*(?P<kind>[a-z-]+)\s*"
    r"(?:=\s*(?P<value>[-+0-9.eE]+)\s*(?P<unit>%|s)?)?\s*"
    r"@\s*(?P<at>[0-9.eE+]+)\s*s?\s*$"
)
_FRACTION_KINDS = {FailureKind.LINK_LOSS, FailureKind.BATTERY}
_VALUE_KINDS = _FRACTION_KINDS | {FailureKind.LINK_DELAY}

__all__ = ["FailureEvent", "FailureSpecError", "parse_fail"]


@dataclass(frozen=True)
class FailureEvent:
    """``failure`` of the vehicle with MAVLink system id ``sys_id`` at sim time ``at_s``."""

    sys_id: int
    at_s: float
    failure: Failure


def parse_fail(spec: str) -> FailureEvent:
    """Parse one ``--fail`` spec; FailureSpecError (a ValueError) says what is wrong."""
    m = _SPEC.match(spec)
    if m is None:
        raise FailureSpecError(
            f"bad --fail {spec!r}: expected SYSID:KIND[=VALUE]@TIMEs, e.g. 3:kill@21s or "
            "2:link-loss=30%@10s"
        )
    try:
        kind = FailureKind(m["kind"])
    except ValueError:
        kinds = ", ".join(k.value for k in FailureKind)
        raise FailureSpecError(
            f"bad --fail {spec!r}: unknown kind {m['kind']!r} ({kinds})"
        ) from None
    sys_id = int(m["sysid"])
    if not 1 <= sys_id <= 255:
        raise FailureSpecError(f"bad --fail {spec!r}: system id must be 1..255")
    raw, unit = m["value"], m["unit"]
    if (raw is None) == (kind in _VALUE_KINDS):
        need = "needs a value, e.g. =30%" if raw is None else "takes no value"
        raise FailureSpecError(f"bad --fail {spec!r}: {kind.value} {need}")
    try:
        value = float(raw) if raw is not None else 0.0
        at_s = float(m["at"])
    except ValueError:
        raise FailureSpecError(f"bad --fail {spec!r}: bad number") from None
    if unit == "%":
        if kind not in _FRACTION_KINDS:
            raise FailureSpecError(f"bad --fail {spec!r}: {kind.value} is not a fraction")
        value /= 100.0
    elif unit == "s" and kind != FailureKind.LINK_DELAY:
        raise FailureSpecError(f"bad --fail {spec!r}: only link-delay takes seconds")
    return FailureEvent(sys_id, at_s, Failure(kind, value))
