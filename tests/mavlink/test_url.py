"""Connection URLs in MAVSDK's spelling."""

from __future__ import annotations

import pytest

from gcs_swarm.mavlink import Endpoint, parse_url


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udpin://0.0.0.0:14540", Endpoint("udpin", host="0.0.0.0", port=14540)),
        ("udpout://10.0.0.5:14540", Endpoint("udpout", host="10.0.0.5", port=14540)),
        ("tcpout://localhost:5760", Endpoint("tcpout", host="localhost", port=5760)),
        ("serial:///dev/ttyUSB0:57600", Endpoint("serial", device="/dev/ttyUSB0", baud=57600)),
    ],
)
def test_good_urls(url: str, expected: Endpoint) -> None:
    assert parse_url(url) == expected
    assert expected.url == url


@pytest.mark.parametrize(
    ("url", "reason"),
    [
        ("0.0.0.0:14540", "no scheme"),
        ("udp://0.0.0.0:14540", "unknown scheme"),
        ("udpin://0.0.0.0", "HOST:PORT"),
        ("udpin://0.0.0.0:abc", "not a number"),
        ("udpin://0.0.0.0:70000", "out of range"),
        ("tcpout://bad host:5760", "not a valid host"),
        ("serial:///dev/ttyUSB0", "must look like"),
        ("serial:///dev/ttyUSB0:fast", "not a number"),
        ("serial://:57600", "serial:///dev/ttyUSB0:57600"),
    ],
)
def test_bad_urls_say_why(url: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        parse_url(url)
