"""Packets lost from each vehicle, counted from MAVLink sequence numbers by the coordinator's
core (both its fast LOCAL_POSITION_NED path and the general one): gaps are losses, across the
255 -> 0 wrap; a late or repeated packet is late, not a loss."""

from __future__ import annotations

import random

from test_session_fake_px4 import _mission

from gcs_swarm.coordinator.core import CoordinatorCore, LinkSpec
from gcs_swarm.coordinator.link_quality import LinkQuality
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mavlink import Packer
from gcs_swarm.mavlink.dialect import mavlink2


def test_gaps_are_losses_across_the_wrap_and_late_packets_are_not() -> None:
    q = LinkQuality()
    # 252 lost; 1 and 2 missing, then 2 comes late (reordered: not lost after all); 3 again
    # (a duplicate: late, no loss taken back)
    for seq in [250, 251, 253, 254, 255, 0, 3, 2, 3, 4]:
        q.note(7, 1, seq)
    c = q.of(7)
    assert (c.received, c.lost, c.late) == (10, 2, 2)
    assert c.loss_fraction == 2 / 12
    q.note(7, 190, 0)  # another component's own numbering: no gap against the autopilot's
    assert q.of(7).lost == 2 and q.of(7).received == 11
    assert q.summary()["7"] == {"received": 11, "lost": 2, "late": 2,
                                "loss_fraction": round(2 / 13, 6)}
    assert q.of(8).loss_fraction == 0.0  # never heard


def test_a_link_that_reorders_but_loses_nothing_reports_no_loss() -> None:
    """Packets delayed by a jitter of a few packet periods arrive out of order (as netem's
    delay 150 ms +- 50 ms does at 60 packets/s): each is counted late once, none lost, over
    several wraps of the 0..255 numbers."""
    rng = random.Random(1)
    arrival = sorted(range(2000), key=lambda k: k + rng.uniform(-6.0, 6.0))
    q = LinkQuality()
    for k in arrival:
        q.note(3, 1, k & 0xFF)
    c = q.of(3)
    assert c.received == 2000 and c.lost == 0 and c.late > 100


def test_a_reordering_lossy_link_reports_its_true_loss() -> None:
    """Every tenth packet lost and the rest reordered: exactly those are counted lost."""
    rng = random.Random(2)
    kept = [k for k in range(3000) if k % 10 != 5]
    arrival = sorted(kept, key=lambda k: k + rng.uniform(-6.0, 6.0))
    q = LinkQuality()
    for k in arrival:
        q.note(3, 1, k & 0xFF)
    # the losses between the lowest and the highest number heard (all of them here)
    assert q.of(3).lost == sum(1 for k in range(min(kept), max(kept)) if k % 10 == 5)


def test_the_core_counts_every_fifth_packet_lost_on_both_paths() -> None:
    mission, _ = _mission(1)
    core = CoordinatorCore(CoordinatorSession(mission), [LinkSpec()])
    packer = Packer(1, 1)
    path = (0, ("127.0.0.1", 14541))
    for k in range(100):
        # every fifth packet packed (numbered) but never sent: a lossy radio
        msg = (mavlink2.MAVLink_local_position_ned_message(k, 0, 0, 0, 0, 0, 0) if k % 2
               else mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
        raw = packer.pack(msg)
        if k % 5 != 4:
            core.receive_datagram(raw, path, k * 0.01)
    c = core.link_quality.of(1)
    assert (c.received, c.lost, c.late) == (80, 19, 0)  # the 100th lost is not yet a gap
