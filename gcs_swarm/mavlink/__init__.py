"""gcs_swarm.mavlink: MAVLink 2 dialect, codec, signing, tlog and byte transports.

Pure layers (``dialect``, ``codec``, ``signing``, ``tlog``, ``url``) have no sockets or clocks;
``udp`` and ``transport`` are thin asyncio adapters that move bytes. Nothing here imports the
rest of gcs_swarm (the simulator uses it too).
"""

from .codec import Frame, FrameParser, Packer, ParserStats
from .dialect import FAST_CRC, MAVLinkMessage, mavlink2
from .signing import SignatureVerifier, SigningCounters, SigningKey, SigningKeyError
from .tlog import TlogWriter
from .udp import DatagramSocket
from .url import Endpoint, parse_url

__all__ = [
    "FAST_CRC",
    "DatagramSocket",
    "Endpoint",
    "Frame",
    "FrameParser",
    "MAVLinkMessage",
    "Packer",
    "ParserStats",
    "SignatureVerifier",
    "SigningCounters",
    "SigningKey",
    "SigningKeyError",
    "TlogWriter",
    "mavlink2",
    "parse_url",
]
