"""Signing under attack, on the coordinator's core (sans-IO, two links): 10 000 hostile frames
of each kind are all rejected and counted by kind, and every legitimate frame sent among them
is accepted.

The kinds: unsigned; signed with another key; a captured frame with its timestamp forged far
into the future (its signature no longer matches); a captured frame replayed on its own link,
and replayed on the other link (one replay state for the whole coordinator: a stream is the
vehicle's (system, component, link id), whichever transport carries it); a validly signed
frame more than a minute old, for a stream never heard (a recording played back later).
"""

from __future__ import annotations

import time

import pytest
from test_core import _fleet, _path

from gcs_swarm.coordinator.core import CoordinatorCore, LinkSpec
from gcs_swarm.mavlink import Packer, SigningKey
from gcs_swarm.mavlink.dialect import mavlink2
from gcs_swarm.mavlink.signing import SIGNATURE_BLOCK_LEN

KEY = SigningKey.from_hex("42" * 32)
OTHER_KEY = SigningKey.from_hex("17" * 32)
N = 10_000


def _position(packer: Packer, k: int) -> bytes:
    return packer.pack(mavlink2.MAVLink_local_position_ned_message(
        k, 0.01 * k, 0.0, -2.0, 0.0, 0.0, 0.0))


def _forged_future(raw: bytes) -> bytes:
    """``raw`` with its signing timestamp moved ten years ahead (the signature kept)."""
    trailer = len(raw) - SIGNATURE_BLOCK_LEN
    ts = int.from_bytes(raw[trailer + 1: trailer + 7], "little") + 10 * 365 * 86400 * 100_000
    return raw[: trailer + 1] + ts.to_bytes(6, "little") + raw[trailer + 7:]


@pytest.fixture
def core() -> CoordinatorCore:
    session, _ = _fleet(2)
    return CoordinatorCore(session, [LinkSpec(), LinkSpec()], signing_key=KEY)


def test_every_hostile_frame_is_rejected_and_every_legitimate_one_accepted(core) -> None:
    legit = Packer(1, 1, signing_key=KEY)
    now_s = 0.0
    captured: list[bytes] = []
    accepted_legit = 0

    def send_legit() -> None:
        nonlocal accepted_legit
        raw = _position(legit, accepted_legit)
        core.receive_datagram(raw, _path(0, 1), now_s)
        captured.append(raw)
        accepted_legit += 1

    hostile = {
        "unsigned": lambda k: _position(unsigned, k),
        "wrong key": lambda k: _position(wrong, k),
        "forged future timestamp": lambda k: _forged_future(captured[k % len(captured)]),
        "replayed in-stream": lambda k: captured[k % len(captured)],
        "stale by two minutes, new stream": lambda k: _position(stale, k),
    }
    unsigned = Packer(1, 1)
    wrong = Packer(1, 1, signing_key=OTHER_KEY)
    stale = Packer(2, 1, signing_key=KEY, now_unix_s=time.time() - 120.0)
    for _ in range(10):
        send_legit()
    for kind, make in hostile.items():
        for k in range(N):
            core.receive_datagram(make(k), _path(0, 1), now_s)
            if k % 100 == 0:
                send_legit()  # the real vehicle keeps talking through the attack
        assert core.link_quality.of(1).received == accepted_legit, kind
    for k in range(N):  # the same captured frames, on the other link
        core.receive_datagram(captured[k % len(captured)], _path(1, 1), now_s)
    send_legit()

    counters = core.signing_counters
    assert counters is not None
    assert counters.unsigned_rejected == N
    assert counters.badsig_rejected == 2 * N  # wrong key, forged timestamps
    assert counters.replay_rejected == 3 * N  # in-stream, other link, stale new stream
    assert counters.accepted == accepted_legit == core.link_quality.of(1).received
    assert core.link_quality.of(2).received == 0  # the stale stream taught nothing
    assert core.paths.paths_of(2) == []
