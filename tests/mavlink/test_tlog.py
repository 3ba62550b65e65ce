"""tlog files written here are read back by pymavlink's mavutil."""

from __future__ import annotations

import struct
from pathlib import Path

from gcs_swarm.mavlink import Packer, TlogWriter
from gcs_swarm.mavlink.dialect import mavlink2  # noqa: F401  (sets MAVLINK20 first)


def test_mavutil_reads_our_tlog(tmp_path: Path) -> None:
    from pymavlink import mavutil

    path = tmp_path / "flight.tlog"
    packer = Packer(1, 1)
    with TlogWriter(path) as tlog:
        for k in range(5):
            msg = packer.mav.local_position_ned_encode(k * 100, float(k), 0.0, -1.0, 0, 0, 0)
            tlog.write(packer.pack(msg), now_unix_s=1.7e9 + k)
        tlog.write(packer.pack(packer.mav.heartbeat_encode(2, 12, 29, 50593792, 3, 3)), 1.7e9 + 5)
    data = path.read_bytes()
    assert struct.unpack(">Q", data[:8])[0] == 1_700_000_000_000_000
    log = mavutil.mavlink_connection(str(path))
    seen = []
    while (m := log.recv_match()) is not None:
        seen.append((m.get_type(), getattr(m, "x", None), round(m._timestamp)))
    assert seen == [("LOCAL_POSITION_NED", float(k), 1_700_000_000 + k) for k in range(5)] + [
        ("HEARTBEAT", None, 1_700_000_005)
    ]
