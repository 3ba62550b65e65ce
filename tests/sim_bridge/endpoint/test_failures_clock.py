"""--fail parsing and the simulation clock's pacing."""

from __future__ import annotations

import pytest

from sim_bridge.autopilot.failures import FailureKind
from sim_bridge.clock import SimClock
from sim_bridge.failures import FailureSpecError, parse_fail


@pytest.mark.parametrize(
    ("spec", "sys_id", "at_s", "kind", "value"),
    [
        ("3:kill@21s", 3, 21.0, FailureKind.KILL, 0.0),
        ("2:link-loss=30%@10s", 2, 10.0, FailureKind.LINK_LOSS, 0.3),
        ("2:link-loss=0.25@10", 2, 10.0, FailureKind.LINK_LOSS, 0.25),
        ("2:link-delay=0.2s@10s", 2, 10.0, FailureKind.LINK_DELAY, 0.2),
        ("2:link-cut@10s", 2, 10.0, FailureKind.LINK_CUT, 0.0),
        ("4:battery=10%@30s", 4, 30.0, FailureKind.BATTERY, 0.1),
    ],
)
def test_fail_specs(spec: str, sys_id: int, at_s: float, kind: FailureKind, value: float) -> None:
    event = parse_fail(spec)
    assert (event.sys_id, event.at_s) == (sys_id, at_s)
    assert event.failure.kind == kind and event.failure.value == pytest.approx(value)


@pytest.mark.parametrize(
    ("spec", "reason"),
    [
        ("kill@21s", "expected SYSID"),
        ("3:explode@1s", "unknown kind"),
        ("3:kill=1@1s", "takes no value"),
        ("3:link-loss@1s", "needs a value"),
        ("3:link-loss=150%@1s", "0..1"),
        ("3:kill@1s@2s", "expected SYSID"),
        ("0:kill@1s", "1..255"),
        ("3:link-delay=5%@1s", "not a fraction"),
    ],
)
def test_bad_fail_specs(spec: str, reason: str) -> None:
    with pytest.raises(FailureSpecError, match=reason):
        parse_fail(spec)


class FakeWall:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_clock_paces_sim_time_at_speed_times_wall() -> None:
    wall = FakeWall()
    clock = SimClock(10.0, wall_s=wall)
    clock.start()
    wall.t += 0.1
    assert clock.target_s() == pytest.approx(1.0)
    assert clock.wall_until_s(1.5) == pytest.approx(0.05)
    for _ in range(250):
        clock.advance(0.004)
    assert clock.lag_s() == pytest.approx(0.0, abs=1e-9)
    assert clock.real_time_factor() == pytest.approx(10.0)


def test_clock_rebases_once_it_falls_behind_instead_of_bursting() -> None:
    wall = FakeWall()
    clock = SimClock(50.0, wall_s=wall, max_lag_s=0.25)
    clock.start()
    wall.t += 1.0  # 50 s of sim time due, none done
    assert clock.check_lag()
    assert clock.rebases == 1 and clock.lag_s() == pytest.approx(0.0)
    assert not clock.check_lag()
    with pytest.raises(ValueError):
        SimClock(0.0)
