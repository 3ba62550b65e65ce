"""The one place pymavlink's generated MAVLink 2 dialect is imported (used as a pure codec).

``MAVLINK20`` must be set before pymavlink's ``mavutil`` is imported anywhere in the process
(it selects the wire version there); the v20 dialect module itself is always MAVLink 2.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink2

MAVLinkMessage = mavlink2.MAVLink_message
MAVError = mavlink2.MAVError

#: True when pymavlink found ``fastcrc`` (2-3x faster CRC than its pure-Python fallback).
FAST_CRC = mavlink2.mcrf4xx is not None

__all__ = ["FAST_CRC", "MAVError", "MAVLinkMessage", "mavlink2"]
