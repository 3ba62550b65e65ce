"""`fly` over lossy links: the built-in simulator's link model (the mission's ``world:
links:``, `sim_bridge.link_model`) between the coordinator and every vehicle, in lockstep at
``--speed max`` (the faults are drawn in simulation time from the mission's seed: the same
fault trace at any speed and load).

The acceptance figures of the reliability issue: with 30 % random loss both ways, and with
bursty loss averaging 10 % plus a 150 +- 50 ms delay, 5 % reordering and 5 % duplication, the
crop field (and case 5 with its four failures, under 30 % loss) completes with coverage >=
99 %, the vehicles d_c apart, no vehicle dropped for a failsafe or a lost link, in at most
1.25 x the lossless run's mission time; and the coordinator reports the loss it saw.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_fly_helpers import MISSIONS, fly_args, footprint_coverage, free_port_bases, read_summary

from gcs_swarm.fly import run_fly
from gcs_swarm.mission.loader import load_mission

pytestmark = pytest.mark.integration

D_C = 0.5  # the paper missions' collision distance
LOSS_30 = "    - {loss: 0.3}\n"
# netem gemodel p = 2.78 %, r = 25 %: 10 % of packets lost on average, in bursts of 4 packets
# on average (80 ms of setpoints at 50 Hz); a burst of 0.8 s (40 setpoints) has probability
# 0.75^40 = 1e-5: bursts "up to 0.8 s"
BURSTY = ("    - {gemodel: {p: 0.0278, r: 0.25}, delay: 0.15, jitter: 0.05, reorder: 0.05, "
          "duplicate: 0.05}\n")
BURSTY_MEAN_LOSS = 0.0278 / (0.0278 + 0.25)
MISSION_TIME_RATIO = 1.25  # the bound on the slow-down a lossy link may cost


def _fly_with_links(tmp: Path, mission_name: str, links: str) -> tuple[int, Path]:
    text = (MISSIONS / mission_name).read_text()
    assert "world:" not in text
    mission = tmp / mission_name
    mission.write_text(f"{text}\nworld:\n  links:\n{links}")
    count = load_mission(mission).vehicles.count
    out = tmp / "out"
    code = run_fly(fly_args(mission, out, speed="max", sim_ports=free_port_bases(count)))
    return code, out


def _done_s(summary: dict[str, Any]) -> float:
    """Mission time at which the mission was done (all vehicles down)."""
    return next(float(e.split()[0]) for e in summary["events"] if e.endswith("phase done"))


def _assert_flown_through_the_faults(summary: dict[str, Any], reference: dict[str, Any],
                                     lost: list[int]) -> None:
    assert summary["completed"], "\n".join(summary["events"])
    assert summary["coverage_fraction"] >= 0.99
    assert summary["min_separation_flight_m"] >= D_C
    # nobody dropped but the mission's own failures: no offboard-loss failsafe (it would show
    # as "dropped: failsafe" or "left offboard"), no link declared lost
    assert summary["vehicles_lost"] == lost and summary["vehicles_dropped"] == lost, \
        [e for e in summary["events"] if "dropped" in e]
    assert _done_s(summary) <= MISSION_TIME_RATIO * _done_s(reference)


def _loss_within(vehicles: dict[str, Any], mean: float, sd_of_share: float) -> None:
    for sid, counts in vehicles.items():
        assert abs(counts["loss_fraction"] - mean) <= 5.0 * sd_of_share, (sid, counts)


def test_crop_field_through_30_percent_loss_both_ways(reference_flight, tmp_path) -> None:
    _, ref_out, _ = reference_flight("sitl-crop-field.yaml", None)
    code, out = _fly_with_links(tmp_path, "sitl-crop-field.yaml", LOSS_30)
    summary = read_summary(out)
    assert code == 0, "\n".join(summary["events"])
    _assert_flown_through_the_faults(summary, read_summary(ref_out), lost=[])
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert footprint_coverage(data[:, 2:4], 32, 40) >= 0.99
    # the coordinator's loss figure (sequence gaps) is the link's: 30 % of each vehicle's
    # packets, within 5 standard errors of a share over the packets it counted
    vehicles = summary["links"]["vehicles"]
    n = min(c["received"] + c["lost"] for c in vehicles.values())
    _loss_within(vehicles, 0.3, math.sqrt(0.3 * 0.7 / n))


def test_case5_failures_through_30_percent_loss_both_ways(reference_flight, tmp_path) -> None:
    """The four scheduled failures still happen (their commands are retried until
    acknowledged), and the survivors re-partition as without loss."""
    _, ref_out, _ = reference_flight("case5-failures.yaml", None)
    code, out = _fly_with_links(tmp_path, "case5-failures.yaml", LOSS_30)
    summary = read_summary(out)
    assert code == 0, "\n".join(summary["events"])
    _assert_flown_through_the_faults(summary, read_summary(ref_out), lost=[2, 5, 7, 9])


def test_crop_field_through_bursty_loss_delay_reorder_and_duplication(reference_flight,
                                                                      tmp_path) -> None:
    _, ref_out, _ = reference_flight("sitl-crop-field.yaml", None)
    code, out = _fly_with_links(tmp_path, "sitl-crop-field.yaml", BURSTY)
    summary = read_summary(out)
    assert code == 0, "\n".join(summary["events"])
    _assert_flown_through_the_faults(summary, read_summary(ref_out), lost=[])
    vehicles = summary["links"]["vehicles"]
    # reordered and duplicated packets are late, not lost: the loss figure is the bursts'.
    # Losses come in runs (mean 1/r packets), so the share's error is that of the number of
    # bursts, n p r / (p + r), each 1/r packets long
    n = min(c["received"] + c["lost"] for c in vehicles.values())
    p, r = 0.0278, 0.25
    bursts = n * p * r / (p + r)
    _loss_within(vehicles, BURSTY_MEAN_LOSS, (1.0 / r) * math.sqrt(bursts) / n)
    assert all(c["late"] > 0 for c in vehicles.values())  # the link did reorder
