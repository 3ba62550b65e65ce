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


BLACKHOLE_S = (60.0, 65.0)  # mission s, in RUN (which starts at about 12 s)
LINK_TIMEOUT_S = 3.0  # PhaseConfig.link_timeout_s: not heard this long = lost


def test_a_vehicle_black_holed_for_5_s_holds_is_lost_and_rejoins(tmp_path) -> None:
    """Vehicle 2's link carries nothing either way for 5 s: the coordinator takes it out of
    the partition, marks it lost within the link timeout + 0.5 s; the vehicle leaves OFFBOARD
    and holds (its offboard-loss failsafe, timed against PX4 in
    tests/sim_bridge/autopilot/test_autopilot_offboard.py); once heard again it is switched
    back and re-integrated, and every tick's partition has each vehicle once."""
    start_s, end_s = BLACKHOLE_S
    rule = f"    - {{vehicle: 2, blackholes: [[{start_s}, {end_s}]]}}\n"
    code, out = _fly_with_links(tmp_path, "sitl-crop-field.yaml", rule)
    summary = read_summary(out)
    events = summary["events"]
    assert code == 0 and summary["completed"], "\n".join(events)
    assert summary["coverage_fraction"] >= 0.99 and summary["min_separation_flight_m"] >= D_C

    def first(text: str) -> float:
        return next(float(e.split()[0]) for e in events if text in e)

    lost_s = first("vehicle 2 dropped: heartbeat lost")
    assert LINK_TIMEOUT_S <= lost_s - start_s <= LINK_TIMEOUT_S + 0.5
    back_s = first("vehicle 2 is back: re-integrated")
    # heard again at the window's end; its mode switch answered within a heartbeat period
    assert end_s <= back_s <= end_s + 2.0
    assert summary["vehicles_lost"] == []  # back in the mission, not lost for good

    tlog = _vehicle2_tlog(out / "flight.tlog")
    # nothing of vehicle 2 reached the coordinator inside the window
    assert not any(start_s + 0.05 < t < end_s for t, _, _ in tlog["positions"])
    # it had left OFFBOARD: PX4 announces the switch back when the coordinator sends it
    assert any(t >= end_s and text == "Mode: Offboard" for t, text in tlog["texts"])
    # and held: it went less than half as far as its last velocity would have taken it
    before = [(p, v) for t, p, v in tlog["positions"] if t <= start_s]
    after = [p for t, p, _ in tlog["positions"] if t >= end_s]
    (p0, v0), p1 = before[-1], after[0]
    assert np.linalg.norm(p1 - p0) <= 0.5 * np.linalg.norm(v0) * (end_s - start_s)

    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    for t in np.unique(data[:, 0]):
        ids = data[data[:, 0] == t, 1]
        assert len(ids) == len(set(ids)), t  # no vehicle twice in a tick's partition


def _vehicle2_tlog(path: Path) -> dict[str, list[Any]]:
    """Vehicle 2's positions (boot s, xy m, vxy m/s) and STATUSTEXTs (boot s, text)."""
    from pymavlink import mavutil

    out: dict[str, list[Any]] = {"positions": [], "texts": []}
    log = mavutil.mavlink_connection(str(path))
    last_s = 0.0
    try:
        while (m := log.recv_match()) is not None:
            if m.get_srcSystem() != 2:
                continue
            if m.get_type() == "LOCAL_POSITION_NED":
                last_s = m.time_boot_ms / 1000.0
                out["positions"].append((last_s, np.array([m.x, m.y]), np.array([m.vx, m.vy])))
            elif m.get_type() == "STATUSTEXT":
                out["texts"].append((last_s, m.text))
    finally:
        log.close()
    return out
