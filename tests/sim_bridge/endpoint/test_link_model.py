"""The link fault model: each fault's statistics, netem's semantics, seeded replay, and the
World applying it per vehicle and per direction.

Tolerances are statistical: a share measured over n independent packets is within 5 standard
errors (sqrt(p (1 - p) / n)) of its probability, which a correct model misses about once in
two million runs (and a seeded run never changes its outcome).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from endpoint_fakes import FakeAutopilot, fake_world

from gcs_swarm.mavlink import FrameParser, Packer, mavlink2
from gcs_swarm.mission.domain import LinkFaultRule
from gcs_swarm.vehicles.simulator import link_spec
from sim_bridge.clock import SimClock
from sim_bridge.link_model import (
    GilbertElliott,
    LinkChannel,
    LinkFaults,
    LinkPlan,
    LinkSpecError,
    parse_link,
)
from sim_bridge.world import SimConfig

N = 40_000


def _five_sigma(p: float, n: int) -> float:
    return 5.0 * math.sqrt(p * (1.0 - p) / n)


def _run(faults: LinkFaults, n: int = N, seed: str = "s", dt_s: float = 0.01
         ) -> list[tuple[float, ...]]:
    ch = LinkChannel(faults, seed)
    return [ch.transmit(k * dt_s) for k in range(n)]


def test_bernoulli_loss_share_and_seeded_replay() -> None:
    out = _run(LinkFaults(loss=0.3))
    lost = sum(1 for a in out if not a) / N
    assert abs(lost - 0.3) <= _five_sigma(0.3, N)
    assert out == _run(LinkFaults(loss=0.3))  # the same seed: the same fate for every packet
    assert out != _run(LinkFaults(loss=0.3), seed="other")


def test_gilbert_elliott_mean_loss_and_bursts_as_netem() -> None:
    """netem gemodel p=1 %, r=10 %, 1-h=100 %: stationary loss p / (p + r) = 9.1 %, lost
    packets come in runs of mean length 1 / r = 10."""
    ge = GilbertElliott(p=0.01, r=0.10)
    n = 400_000
    lost = np.array([not a for a in _run(LinkFaults(burst=ge), n=n)])
    assert ge.mean_loss == pytest.approx(0.01 / 0.11)
    # runs are correlated: the share's error is that of ~n p r / (p + r) independent bursts
    bursts = n * ge.p * ge.r / (ge.p + ge.r)
    assert abs(lost.mean() - ge.mean_loss) <= 5.0 * (1.0 / ge.r) * math.sqrt(bursts) / n
    edges = np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0]))
    runs = edges[1::2] - edges[::2]
    # run lengths are geometric with mean 1/r and sd sqrt(1 - r)/r
    assert abs(runs.mean() - 1.0 / ge.r) <= 5.0 * (math.sqrt(1.0 - ge.r) / ge.r) / math.sqrt(
        len(runs))


def test_delay_jitter_reorder_and_duplication() -> None:
    faults = LinkFaults(delay_s=0.15, jitter_s=0.05, reorder=0.05, duplicate=0.05)
    out = _run(faults)
    sent = [k * 0.01 for k in range(N)]
    copies = [len(a) for a in out]
    assert set(copies) == {1, 2}  # no loss configured: nothing lost
    assert abs(copies.count(2) / N - 0.05) <= _five_sigma(0.05, N)
    delays = np.array([t - s for s, a in zip(sent, out, strict=True) for t in a])
    skipped = delays < 1e-12  # reordered: no delay at all (netem's reorder)
    assert abs(skipped.mean() - 0.05) <= _five_sigma(0.05, len(delays))
    kept = delays[~skipped]
    assert kept.min() >= 0.10 - 1e-12 and kept.max() <= 0.20 + 1e-12  # D +- J
    # uniform in D +- J: its mean is D, its sd J / sqrt(3)
    assert abs(kept.mean() - 0.15) <= 5.0 * (0.05 / math.sqrt(3)) / math.sqrt(len(kept))
    arrivals = [t for a in out for t in a]
    assert any(b < a for a, b in itertools.pairwise(arrivals))  # overtaking


def test_black_hole_window_loses_everything_inside_and_nothing_outside() -> None:
    out = _run(LinkFaults(blackholes=((10.0, 15.0),)), n=3000)
    for k, a in enumerate(out):
        assert (a == ()) == (10.0 <= k * 0.01 < 15.0), k


def test_plan_rules_for_one_vehicle_win_over_rules_for_all() -> None:
    plan = LinkPlan((*parse_link("loss=10%"), *parse_link("2:down:loss=50%")), seed=3)
    assert plan.faults(1, "down").loss == 0.1 and plan.faults(2, "up").loss == 0.1
    assert plan.faults(2, "down").loss == 0.5
    assert not plan.faults(2, "down").burst
    # channels of different vehicles and directions draw from their own streams
    a = [plan.channel(1, "up").transmit(0.0) for _ in range(50)]
    b = [plan.channel(1, "down").transmit(0.0) for _ in range(50)]
    assert a != b


@pytest.mark.parametrize("spec,why", [
    ("2:sideways:loss=1%", "neither a system id"),
    ("loss=130%", "fraction in 0..1"),
    ("delay=0.1,jitter=0.2", "exceeds the delay"),
    ("reorder=5%", "needs a delay"),
    ("loss=5%,gemodel=1%/10%", "either loss"),
    ("gemodel=1%", "P/R"),
    ("blackhole=10", "START-END"),
    ("colour=red", "unknown key"),
    ("300:loss=1%", "neither a system id"),
])
def test_bad_specs_say_what_is_wrong(spec: str, why: str) -> None:
    with pytest.raises(LinkSpecError, match=why):
        parse_link(spec)


class ChattyAutopilot(FakeAutopilot):
    """A HEARTBEAT at every autopilot update (125 Hz): enough packets for statistics."""

    def update(self, now_s: float, state: Any, i: int) -> list[Any]:
        return [mavlink2.MAVLink_heartbeat_message(2, 12, 1, 0, 4, 3)]


def test_world_applies_each_vehicles_downlink_faults_with_sequence_gaps() -> None:
    """Vehicle 2's telemetry loses 30 %, vehicle 1's none: what reaches the ground station
    shows it, and the lost packets still use up sequence numbers (as a radio loses them)."""
    config = SimConfig(count=2, links=tuple(parse_link("2:down:loss=30%")), seed=7)
    got: dict[int, list[int]] = {0: [], 1: []}
    parser = FrameParser()

    def send(i: int, raw: bytes) -> None:
        got[i].extend(f.seq for f in parser.feed_datagram(raw))

    world = fake_world(config, send, SimClock(1.0))
    world.autopilots = [ChattyAutopilot(1), ChattyAutopilot(2)]
    steps = 20_000  # 80 s at 250 Hz: 10 000 packets per vehicle
    for _ in range(steps):
        world.step()
    n = steps // world.autopilot_every
    assert len(got[0]) == n
    assert abs(1.0 - len(got[1]) / n - 0.3) <= _five_sigma(0.3, n)
    gaps = sum((b - a) % 256 - 1 for a, b in itertools.pairwise(got[1]))
    assert gaps + len(got[1]) >= n - 255  # every lost packet is a gap in the sequence
    assert world.link_stats[1].tx_dropped == n - len(got[1])
    assert world.links_down[1].counters.lost == n - len(got[1])


def test_world_delays_uplink_commands_in_simulation_time() -> None:
    """A 0.2 s uplink delay: a command queued at sim time t reaches the autopilot at the
    first step at or after t + 0.2 s (one 4 ms physics step of resolution)."""
    config = SimConfig(count=1, links=tuple(parse_link("up:delay=0.2s")))
    world = fake_world(config, lambda i, raw: None, SimClock(1.0))
    ap = world.autopilots[0]
    assert isinstance(ap, FakeAutopilot)
    raw = Packer(245, 190).pack(mavlink2.MAVLink_command_long_message(
        1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(10):
        world.step()
    sent_s = world.clock.now_s
    world.receive(0, FrameParser().feed_datagram(raw))
    while not ap.received:
        world.step()
    (_, at_s), = ap.received
    assert sent_s + 0.2 <= at_s + 1e-9 <= sent_s + 0.2 + world.dt_s + 1e-9


@pytest.mark.parametrize("rule", [
    LinkFaultRule(loss=0.3),
    LinkFaultRule(sys_id=2, direction="down", gemodel=(0.0278, 0.25, 1.0, 0.0), delay_s=0.15,
                  jitter_s=0.05, reorder=0.05, duplicate=0.05,
                  blackholes_s=((1e-05, 2.5), (60.0, 65.0))),
])
def test_the_mission_rule_fly_passes_is_the_one_the_simulator_applies(rule) -> None:
    """`fly` writes each ``world: links:`` rule as a ``--link`` (gcs_swarm never imports
    sim_bridge); the simulator reads back exactly the rule's values."""
    rules = parse_link(link_spec(rule))
    directions = ["up", "down"] if rule.direction == "both" else [rule.direction]
    assert [r.direction for r in rules] == directions
    for r in rules:
        f = r.faults
        assert r.sys_id == rule.sys_id
        assert (f.loss, f.duplicate, f.reorder, f.delay_s, f.jitter_s, f.blackholes) == (
            rule.loss, rule.duplicate, rule.reorder, rule.delay_s, rule.jitter_s,
            rule.blackholes_s)
        assert (None if f.burst is None else (f.burst.p, f.burst.r, f.burst.loss_bad,
                                              f.burst.loss_good)) == rule.gemodel
