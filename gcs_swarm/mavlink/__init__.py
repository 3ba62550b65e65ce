"""gcs_swarm.mavlink: MAVLink 2 codec, signing, tlog and asyncio links (bytes -> codec -> link).

Pure layers (``codec``, ``signing``, ``tlog``, ``url``) have no sockets or clocks; ``udp`` and
``link`` are thin asyncio adapters. Nothing here imports the rest of gcs_swarm (the simulator
uses it too).
"""

from .codec import Frame, FrameParser, Packer, ParserStats
from .dialect import FAST_CRC, MAVLinkMessage, mavlink2
from .link import Link, LinkError, SerialLink, TcpLink, UdpLink, make_link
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
    "Link",
    "LinkError",
    "MAVLinkMessage",
    "Packer",
    "ParserStats",
    "SerialLink",
    "SignatureVerifier",
    "SigningCounters",
    "SigningKey",
    "SigningKeyError",
    "TcpLink",
    "TlogWriter",
    "UdpLink",
    "make_link",
    "mavlink2",
    "parse_url",
]
