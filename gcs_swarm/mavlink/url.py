"""Connection URLs in MAVSDK's spelling, parsed into typed endpoints.

``udpin://HOST:PORT`` listen (answer each system id at its own source address),
``udpout://HOST:PORT`` send to a fixed remote (and listen on an ephemeral port),
``tcpout://HOST:PORT`` TCP client, ``serial:///dev/ttyUSB0:57600`` serial device and baud rate.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import Literal

Scheme = Literal["udpin", "udpout", "tcpout", "serial"]
_SCHEMES: tuple[Scheme, ...] = ("udpin", "udpout", "tcpout", "serial")


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection URL. ``host``/``port`` for network schemes, ``device``/``baud`` for
    serial."""

    scheme: Scheme
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def url(self) -> str:
        """The URL this endpoint was parsed from (normalised)."""
        if self.scheme == "serial":
            return f"serial://{self.device}:{self.baud}"
        return f"{self.scheme}://{self.host}:{self.port}"


def parse_url(url: str) -> Endpoint:
    """Parse a MAVSDK-style connection URL; ValueError with the reason if it is malformed."""
    if "://" not in url:
        raise ValueError(
            f"connection URL {url!r} has no scheme: expected one of "
            + ", ".join(f"{s}://" for s in _SCHEMES)
        )
    scheme, rest = url.split("://", 1)
    if scheme not in _SCHEMES:
        raise ValueError(
            f"connection URL {url!r}: unknown scheme {scheme!r} (expected one of "
            + ", ".join(_SCHEMES)
            + ")"
        )
    if scheme == "serial":
        device, sep, baud_text = rest.rpartition(":")
        if not sep or not device:
            raise ValueError(f"serial URL {url!r} must look like serial:///dev/ttyUSB0:57600")
        baud = _parse_int(baud_text, url, "baud rate")
        if baud <= 0:
            raise ValueError(f"serial URL {url!r}: baud rate must be positive")
        return Endpoint("serial", device=device, baud=baud)
    host, sep, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or not host:
        raise ValueError(f"connection URL {url!r} must look like {scheme}://HOST:PORT")
    port = _parse_int(port_text, url, "port")
    lowest = 0 if scheme == "udpin" else 1  # udpin://HOST:0 listens on an ephemeral port
    if not lowest <= port < 65536:
        raise ValueError(f"connection URL {url!r}: port {port} out of range {lowest}..65535")
    _check_host(host, url)
    return Endpoint(scheme, host=host, port=port)  # type: ignore[arg-type]


def _parse_int(text: str, url: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"connection URL {url!r}: {what} {text!r} is not a number") from None


def _check_host(host: str, url: str) -> None:
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    labels = host.split(".")
    if not all(label and len(label) <= 63 and label.replace("-", "").isalnum() for label in labels):
        raise ValueError(f"connection URL {url!r}: {host!r} is not a valid host name or address")
