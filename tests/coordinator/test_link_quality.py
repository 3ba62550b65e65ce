"""Packets lost from each vehicle, counted from MAVLink sequence numbers by the coordinator's
core (both its fast LOCAL_POSITION_NED path and the general one): gaps are losses, across the
255 -> 0 wrap; a late or repeated packet is late, not a loss."""

from __future__ import annotations

from test_session_fake_px4 import _mission

from gcs_swarm.coordinator.core import CoordinatorCore, LinkSpec
from gcs_swarm.coordinator.link_quality import LinkQuality
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mavlink import Packer
from gcs_swarm.mavlink.dialect import mavlink2


def test_gaps_are_losses_across_the_wrap_and_late_packets_are_not() -> None:
    q = LinkQuality()
    for seq in [250, 251, 253, 254, 255, 0, 3, 2, 3, 4]:  # 252 lost; 1, 2 lost; 2 late; 3 again
        q.note(7, 1, seq)
    c = q.of(7)
    assert (c.received, c.lost, c.late) == (10, 3, 2)
    assert c.loss_fraction == 3 / 13
    q.note(7, 190, 0)  # another component's own numbering: no gap against the autopilot's
    assert q.of(7).lost == 3 and q.of(7).received == 11
    assert q.summary()["7"] == {"received": 11, "lost": 3, "late": 2,
                                "loss_fraction": round(3 / 14, 6)}
    assert q.of(8).loss_fraction == 0.0  # never heard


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
