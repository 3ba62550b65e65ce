"""Signing: pymavlink-compatible signatures, unsigned/bad/replayed packets rejected and counted."""

from __future__ import annotations

import pytest

from gcs_swarm.mavlink import (
    FrameParser,
    Packer,
    SignatureVerifier,
    SigningKey,
    SigningKeyError,
    mavlink2,
)
from gcs_swarm.mavlink.signing import SIGNING_EPOCH_UNIX_S

KEY = SigningKey(bytes(range(32)))
NOW_UNIX_S = 1.75e9


def _verifier() -> SignatureVerifier:
    return SignatureVerifier(KEY, now_unix_s=lambda: NOW_UNIX_S)


def _heartbeat(packer: Packer) -> bytes:
    return packer.pack(packer.mav.heartbeat_encode(6, 8, 0, 0, 4, 3))


def test_key_from_hex_and_errors() -> None:
    assert SigningKey.from_hex("00" * 32).secret == bytes(32)
    assert SigningKey.from_hex("0x" + "ab" * 32).secret == b"\xab" * 32
    with pytest.raises(SigningKeyError, match="64 hex digits"):
        SigningKey.from_hex("abcd")
    with pytest.raises(SigningKeyError, match="not hexadecimal"):
        SigningKey.from_hex("zz" * 32)
    assert "00" not in repr(SigningKey(bytes(32)))


def test_signed_packets_verify_with_pymavlink_and_with_us() -> None:
    packer = Packer(1, 1, signing_key=KEY, link_id=3, now_unix_s=NOW_UNIX_S)
    raw = _heartbeat(packer)
    assert raw[2] & 0x01 and len(raw) == 12 + 9 + 13
    # pymavlink's own checker accepts it
    ref = mavlink2.MAVLink(None)
    ref.signing.secret_key = KEY.secret
    ref.signing.timestamp = 0
    msg = ref.decode(bytearray(raw))
    assert msg.get_signed() and msg.get_link_id() == 3
    parser = FrameParser(verifier=_verifier())
    frames = parser.feed_datagram(raw)
    assert len(frames) == 1 and frames[0].signed
    assert parser.verifier is not None and parser.verifier.counters.accepted == 1


def test_pymavlink_signed_packets_are_accepted() -> None:
    mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
    mav.signing.secret_key = KEY.secret
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = int((NOW_UNIX_S - SIGNING_EPOCH_UNIX_S) * 1e5)
    raw = mav.heartbeat_encode(6, 8, 0, 0, 4, 3).pack(mav)
    verifier = _verifier()
    assert verifier.check(raw, 0)


def test_unsigned_wrong_key_and_replay_are_rejected_and_counted() -> None:
    verifier = _verifier()
    good = Packer(1, 1, signing_key=KEY, now_unix_s=NOW_UNIX_S)
    wrong = Packer(1, 1, signing_key=SigningKey(b"\x01" * 32), now_unix_s=NOW_UNIX_S + 1)
    unsigned = Packer(1, 1)
    first = _heartbeat(good)
    assert verifier.check(first, 0)
    assert not verifier.check(_heartbeat(unsigned), 0)
    assert not verifier.check(_heartbeat(wrong), 0)
    assert not verifier.check(first, 0)  # replay of an accepted packet
    assert verifier.check(_heartbeat(good), 0)  # the real sender goes on
    assert verifier.counters.as_dict() == {
        "accepted": 2,
        "unsigned_accepted": 0,
        "unsigned_rejected": 1,
        "badsig_rejected": 1,
        "replay_rejected": 1,
    }


def test_forged_future_timestamp_does_not_lock_out_the_real_sender() -> None:
    verifier = _verifier()
    forger = Packer(1, 1, signing_key=SigningKey(b"\x02" * 32), now_unix_s=NOW_UNIX_S + 3600)
    assert not verifier.check(_heartbeat(forger), 0)
    assert verifier.check(_heartbeat(Packer(1, 1, signing_key=KEY, now_unix_s=NOW_UNIX_S)), 0)


def test_streams_are_per_sysid_compid_link_id() -> None:
    verifier = _verifier()
    a = Packer(1, 1, signing_key=KEY, now_unix_s=NOW_UNIX_S)
    b = Packer(2, 1, signing_key=KEY, now_unix_s=NOW_UNIX_S - 10)  # older clock, other stream
    c = Packer(1, 1, signing_key=KEY, link_id=1, now_unix_s=NOW_UNIX_S - 10)
    assert verifier.check(_heartbeat(a), 0)
    assert verifier.check(_heartbeat(b), 0)
    assert verifier.check(_heartbeat(c), 0)


def test_new_stream_older_than_a_minute_is_a_replay() -> None:
    verifier = _verifier()
    stale = Packer(4, 1, signing_key=KEY, now_unix_s=NOW_UNIX_S - 120)
    assert not verifier.check(_heartbeat(stale), 0)
    assert verifier.counters.replay_rejected == 1


def test_radio_status_is_accepted_unsigned_by_default() -> None:
    verifier = _verifier()
    packer = Packer(51, 68)
    raw = packer.pack(packer.mav.radio_status_encode(100, 90, 50, 10, 20, 0, 0))
    assert verifier.check(raw, 109)
    assert verifier.counters.unsigned_accepted == 1
