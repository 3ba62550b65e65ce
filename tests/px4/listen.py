"""Listen to vehicles on UDP ports and write what they say as JSON lines, until killed or
``--duration-s`` is over: ``{"t": monotonic s, "sys": id, "type": ..., ...}`` for HEARTBEAT
(custom_mode, base_mode) and LOCAL_POSITION_NED (x, y, z, vx, vy, vz, time_boot_ms).

Run it inside the test's namespace on PX4's GCS port (14550: every SITL instance streams there
from boot) to watch vehicles without taking the ports a coordinator uses.

With ``--heartbeat-hz`` it asks each vehicle (SET_MESSAGE_INTERVAL on the link it was heard on,
repeated until acknowledged) for HEARTBEAT at that rate, so a mode change is timed to a tenth of
a second rather than to PX4's default 1 Hz.

    python3 tests/px4/listen.py --port 14550 --out FILE [--duration-s S] [--heartbeat-hz HZ]
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import time

from gcs_swarm.mavlink import FrameParser, Packer, mavlink2

RETRY_S = 0.5  # re-ask a vehicle that has not acknowledged the heartbeat rate yet


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, action="append", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--duration-s", type=float, default=3600.0)
    ap.add_argument("--heartbeat-hz", type=float, default=None)
    a = ap.parse_args()
    packer = Packer(255, 190)  # a GCS's ids, as QGroundControl's
    asked: dict[int, float] = {}  # system id -> when last asked (not yet acknowledged)
    acked: set[int] = set()
    socks = []
    for port in a.port:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.setblocking(False)
        socks.append(s)
    parser = FrameParser()
    end = time.monotonic() + a.duration_s
    with open(a.out, "w", buffering=1) as out:
        print("listening", flush=True)
        while time.monotonic() < end:
            got = False
            for s in socks:
                try:
                    data, addr = s.recvfrom(65535)
                except BlockingIOError:
                    continue
                got = True
                now = time.monotonic()
                for f in parser.feed_datagram(data):
                    msg = f.msg
                    if msg is None or f.comp_id != 1:
                        continue
                    kind = msg.get_type()
                    if a.heartbeat_hz and f.sys_id not in acked:
                        if kind == "COMMAND_ACK" and msg.command == \
                                mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL and msg.result == 0:
                            acked.add(f.sys_id)
                        elif now - asked.get(f.sys_id, -RETRY_S) >= RETRY_S:
                            asked[f.sys_id] = now
                            s.sendto(packer.pack(packer.mav.command_long_encode(
                                f.sys_id, 1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                mavlink2.MAVLINK_MSG_ID_HEARTBEAT, 1e6 / a.heartbeat_hz,
                                0, 0, 0, 0, 0)), addr)
                    row: dict[str, object] = {"t": now, "sys": f.sys_id, "type": kind}
                    if kind == "HEARTBEAT":
                        row.update(custom_mode=msg.custom_mode, base_mode=msg.base_mode)
                    elif kind == "LOCAL_POSITION_NED":
                        row.update(x=msg.x, y=msg.y, z=msg.z, vx=msg.vx, vy=msg.vy, vz=msg.vz,
                                   time_boot_ms=msg.time_boot_ms)
                    else:
                        continue
                    out.write(json.dumps(row) + "\n")
            if not got:
                time.sleep(0.002)
    return 0


if __name__ == "__main__":
    sys.exit(main())
