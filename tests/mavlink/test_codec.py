"""Codec: packer/parser round trips against pymavlink, streaming, resync, fast path."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from gcs_swarm.mavlink import (
    FAST_CRC,
    FrameParser,
    Packer,
    SignatureVerifier,
    SigningKey,
    mavlink2,
)
from gcs_swarm.mavlink.codec import FAST_LAYOUTS


def _messages(mav: mavlink2.MAVLink) -> list[mavlink2.MAVLink_message]:
    return [
        mav.heartbeat_encode(2, 12, 29, 50593792, 3, 3),
        mav.local_position_ned_encode(1000, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3),
        mav.statustext_encode(4, b"Arming denied: no position", 0, 0),
        mav.attitude_quaternion_encode(5, 1, 0, 0, 0, 0.1, 0.2, 0.3, [1, 0, 0, 0]),
        mav.home_position_encode(
            473977420, 85455940, 488000, 0.1, 0.2, 0.3, [1, 0, 0, 0], 0, 0, 0, 9
        ),
        mav.battery_status_encode(
            0, 1, 1, 32767, [16200] + [65535] * 9, -100, -1, -1, 100, 0, 1, [0, 0, 0, 0], 0, 0
        ),
        mav.param_value_encode(b"MIS_TAKEOFF_ALT", 2.5, 9, 100, 3),
        mav.command_long_encode(1, 1, 400, 0, 1, float("nan"), 0, 0, 0, 0, 0),
    ]


def test_fastcrc_is_used() -> None:
    assert FAST_CRC


def test_round_trip_matches_pymavlink_decode() -> None:
    packer = Packer(7, 1)
    raws = [packer.pack(m) for m in _messages(packer.mav)]
    frames = FrameParser().feed(b"".join(raws))
    reference = mavlink2.MAVLink(None)
    assert [f.raw for f in frames] == raws
    for seq, (raw, frame) in enumerate(zip(raws, frames, strict=True)):
        expected = reference.decode(bytearray(raw))
        assert frame.msg is not None
        assert str(frame.msg) == str(expected)
        for name in expected.get_fieldnames():  # same values and types (char[] -> str)
            got, want = getattr(frame.msg, name), getattr(expected, name)
            assert type(got) is type(want) and (got == want or got != got), name
        assert frame.msg.get_srcSystem() == 7 and frame.msg.get_srcComponent() == 1
        assert frame.seq == seq == frame.msg.get_seq()
        assert frame.msg.get_msgbuf() == bytearray(raw)
        assert raw[0] == 0xFD  # MAVLink 2 on the wire


def test_sequence_numbers_wrap_per_packer() -> None:
    a, b = Packer(1, 1), Packer(2, 1)
    hb = a.mav.heartbeat_encode(2, 12, 0, 0, 3, 3)
    seqs = [FrameParser().feed(a.pack(hb))[0].seq for _ in range(257)]
    assert seqs[:3] == [0, 1, 2] and seqs[255] == 255 and seqs[256] == 0
    assert FrameParser().feed(b.pack(hb))[0].seq == 0


def test_stream_split_at_every_byte_boundary() -> None:
    packer = Packer(3, 1)
    blob = b"".join(packer.pack(m) for m in _messages(packer.mav))
    for cut in range(1, len(blob)):
        parser = FrameParser()
        frames = parser.feed(blob[:cut]) + parser.feed(blob[cut:])
        assert len(frames) == 8, cut


def test_junk_and_corrupt_packets_are_skipped_and_parsing_resyncs() -> None:
    packer = Packer(3, 1)
    good = [packer.pack(m) for m in _messages(packer.mav)[:3]]
    corrupt = bytearray(good[1])
    corrupt[12] ^= 0xFF
    parser = FrameParser()
    frames = parser.feed(b"\x00\x01junk" + good[0] + bytes(corrupt) + b"\xfd\x09" + good[2])
    assert [f.msg_id for f in frames] == [0, 253]  # the corrupt LOCAL_POSITION_NED is gone
    assert parser.stats.crc_errors >= 1
    assert parser.stats.junk_bytes > 0


def test_fast_path_decodes_only_wanted_ids_and_counts_the_rest() -> None:
    packer = Packer(9, 1)
    mav = packer.mav
    hb = packer.pack(mav.heartbeat_encode(2, 12, 0, 0, 3, 3))
    att = packer.pack(mav.attitude_encode(1, 0.1, 0.2, 0.3, 0, 0, 0))
    parser = FrameParser(wanted_ids={0})
    frames = parser.feed_datagram(hb + att + att)
    assert [(f.msg_id, f.msg is not None) for f in frames] == [(0, True), (30, False), (30, False)]
    assert frames[1].raw == att  # kept raw for the tlog
    assert parser.skipped_by_id[30] == 2 and parser.stats.decoded == 1
    dropping = FrameParser(wanted_ids={0}, keep_undecoded=False)
    assert [f.msg_id for f in dropping.feed_datagram(hb + att)] == [0]


def test_truncated_datagram_tail_is_dropped_not_carried_over() -> None:
    packer = Packer(1, 1)
    hb = packer.pack(packer.mav.heartbeat_encode(2, 12, 0, 0, 3, 3))
    parser = FrameParser()
    assert len(parser.feed_datagram(hb + hb[:5])) == 1
    assert parser.stats.junk_bytes == 5
    assert len(parser.feed_datagram(hb)) == 1


def test_mavlink1_frames_are_decoded() -> None:
    mav1 = mavlink2.MAVLink(None, srcSystem=5, srcComponent=1)
    raw = mav1.heartbeat_encode(6, 8, 0, 0, 4, 3).pack(mav1, force_mavlink1=True)
    frames = FrameParser().feed(raw)
    assert raw[0] == 0xFE and frames[0].sys_id == 5 and frames[0].msg.type == 6  # type: ignore[union-attr]


@pytest.mark.parametrize("bad", [(0, 1), (256, 1), (1, 300)])
def test_packer_rejects_bad_ids(bad: tuple[int, int]) -> None:
    with pytest.raises(ValueError):
        Packer(*bad)


# --- fast packer (SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET) ---------------------

_SPECIAL_F32 = [0.0, -0.0, float("nan"), float("inf"), float("-inf"), 1.0, -1e-30, 3.4e38]


def _rand_float(rng: np.random.Generator) -> float:
    """Mostly zeros and specials (so trailing fields truncate), else a random float."""
    r = rng.random()
    if r < 0.4:
        return 0.0
    if r < 0.6:
        return _SPECIAL_F32[int(rng.integers(len(_SPECIAL_F32)))]
    return float(rng.normal(0.0, 10.0 ** float(rng.integers(-3, 4))))


def _rand_int(rng: np.random.Generator, hi: int) -> int:
    """0 (truncated when last on the wire), the maximum, or uniform in 0..hi."""
    r = rng.random()
    return 0 if r < 0.3 else hi if r < 0.4 else int(rng.integers(0, hi + 1))


def _position_target(rng: np.random.Generator, mask: int) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        _rand_int(rng, 0xFFFFFFFF), _rand_int(rng, 255), _rand_int(rng, 255),
        _rand_int(rng, 255), mask, *(_rand_float(rng) for _ in range(11)))


def _attitude_target(rng: np.random.Generator, mask: int) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_set_attitude_target_message(
        _rand_int(rng, 0xFFFFFFFF), _rand_int(rng, 255), _rand_int(rng, 255), mask,
        [_rand_float(rng) for _ in range(4)], *(_rand_float(rng) for _ in range(4)))


def _reference_bytes(msg: mavlink2.MAVLink_message, seq: int, sys_id: int,
                     comp_id: int) -> bytes:
    ref = mavlink2.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    ref.seq = seq
    return bytes(msg.pack(ref))


def test_fast_layouts_cover_the_setpoint_messages() -> None:
    assert set(FAST_LAYOUTS) == {mavlink2.MAVLink_set_position_target_local_ned_message,
                                 mavlink2.MAVLink_set_attitude_target_message}


@pytest.mark.parametrize("kind", ["position", "attitude"])
def test_fast_packer_bytes_equal_pymavlink_for_random_fields_and_every_type_mask(
        kind: str) -> None:
    rng = np.random.default_rng(84 if kind == "position" else 82)
    make, n_masks = ((_position_target, 1 << 16) if kind == "position"
                     else (_attitude_target, 1 << 8))
    packer = Packer(245, 190)
    lengths = set()
    for i in range(n_masks):
        msg = make(rng, i)
        seq = packer.mav.seq
        raw = packer.pack(msg)
        assert raw == _reference_bytes(msg, seq, 245, 190), (i, vars(msg))
        lengths.add(raw[1])
    assert packer.packets == n_masks
    assert min(lengths) < FAST_LAYOUTS[type(msg)].struct.size  # truncation was exercised


@pytest.mark.parametrize("make", [_position_target, _attitude_target])
def test_fast_packer_all_zero_payload_keeps_one_byte(
        make: Callable[[np.random.Generator, int], mavlink2.MAVLink_message]) -> None:
    msg = make(np.random.default_rng(0), 0)
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        zero = [0.0] * len(value) if isinstance(value, list) else type(value)(0)
        setattr(msg, name, zero)
    raw = Packer(1, 1).pack(msg)
    assert raw[1] == 1 and raw == _reference_bytes(msg, 0, 1, 1)


def test_fast_packets_interleave_sequence_numbers_and_decode_with_pymavlink() -> None:
    rng = np.random.default_rng(7)
    packer = Packer(245, 190)
    hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    msgs = []
    for k in range(600):  # past two wraps of the 8-bit sequence
        r = k % 3
        msgs.append(hb if r == 0 else _position_target(rng, 0x0DC0) if r == 1
                    else _attitude_target(rng, 0x07))
    raws = [packer.pack(m) for m in msgs]
    assert [raw[4] for raw in raws] == [k & 0xFF for k in range(600)]
    assert packer.packets == 600 and packer.mav.seq == 600 & 0xFF
    reference = mavlink2.MAVLink(None)
    reference.robust_parsing = False
    decoded = reference.parse_buffer(b"".join(raws))
    assert decoded is not None and len(decoded) == 600
    for k, (msg, got) in enumerate(zip(msgs, decoded, strict=True)):
        assert got.get_type() == msg.get_type() and got.get_seq() == k & 0xFF
        assert got.get_srcSystem() == 245 and got.get_srcComponent() == 190
        for name in msg.get_fieldnames():
            want, have = getattr(msg, name), getattr(got, name)
            want_f32 = np.array(want, dtype=np.float32) if isinstance(want, float | list) else want
            np.testing.assert_array_equal(have, want_f32, err_msg=name)
    parser = FrameParser()
    frames = parser.feed(b"".join(raws))
    assert [f.seq for f in frames] == [k & 0xFF for k in range(600)]
    assert parser.stats.crc_errors == 0 and parser.stats.junk_bytes == 0


def test_signing_packer_falls_back_to_pymavlink_and_signs_setpoints() -> None:
    key = SigningKey(b"\x05" * 32)
    packer = Packer(245, 190, signing_key=key, now_unix_s=1.8e9)
    msg = _position_target(np.random.default_rng(1), 0x0DC0)
    raw = packer.pack(msg)
    assert raw[2] == 0x01  # MAVLink 2 incompat flag: signed
    frames = FrameParser(
        verifier=SignatureVerifier(key, now_unix_s=lambda: 1.8e9)).feed(raw)
    assert len(frames) == 1 and frames[0].signed and frames[0].msg is not None
    assert frames[0].msg.type_mask == 0x0DC0


@pytest.mark.parametrize("signed", [False, True])
def test_pack_many_gives_the_bytes_and_sequence_numbers_of_pack_one_by_one(signed: bool) -> None:
    rng = np.random.default_rng(11)
    hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    msgs = [hb if k % 5 == 0 else _position_target(rng, 0x0DC7) if k % 5 < 4
            else _attitude_target(rng, 0x07) for k in range(300)]  # past a sequence wrap
    key = SigningKey(b"\x07" * 32) if signed else None
    one = Packer(245, 190, signing_key=key, now_unix_s=1.8e9)
    many = Packer(245, 190, signing_key=key, now_unix_s=1.8e9)
    one.mav.seq = many.mav.seq = 250
    expected = [one.pack(m) for m in msgs[:150]] + [one.pack(m) for m in msgs[150:]]
    got = many.pack_many(msgs[:150]) + many.pack_many(msgs[150:])
    assert got == expected
    assert many.mav.seq == one.mav.seq == (250 + 300) & 0xFF and many.packets == 300
    assert [f.seq for f in FrameParser().feed(b"".join(got))] == [
        (250 + k) & 0xFF for k in range(300)]


def test_decoded_messages_equal_pymavlink_for_every_message_type() -> None:
    """Every dialect message with random fields (arrays, char[], trimmed zero tails) decodes to
    the values, types and header pymavlink's own parser gives."""
    rng = np.random.default_rng(3)
    sender = mavlink2.MAVLink(None, srcSystem=9, srcComponent=4)
    reference = mavlink2.MAVLink(None)
    parser = FrameParser()
    checked = 0
    for cls in mavlink2.mavlink_map.values():
        args: list[object] = []
        for k, ftype in enumerate(cls.fieldtypes):
            length = cls.array_lengths[cls.orders[k]]
            if ftype == "char":
                args.append(b"ab\x00c"[: int(rng.integers(0, 4))] if length else b"a")
                continue
            if ftype.startswith(("float", "double")):
                def value() -> object:
                    return float(np.float32(rng.uniform(-1e3, 1e3)))
            else:
                top = 2 ** (int("".join(c for c in ftype if c.isdigit())) - 1)
                def value(top: int = top) -> object:
                    return 0 if rng.random() < 0.3 else int(rng.integers(0, top))
            args.append([value() for _ in range(length)] if length else value())
        raw = bytes(cls(*args).pack(sender))
        (frame,) = parser.feed_datagram(raw)
        want = reference.decode(bytearray(raw))
        got = frame.msg
        assert got is not None and type(got) is type(want) and got == want, cls.msgname
        for name in want.get_fieldnames():
            a, b = getattr(got, name), getattr(want, name)
            assert type(a) is type(b) and (a == b or a != a), (cls.msgname, name)
        assert (got.get_srcSystem(), got.get_srcComponent(), got.get_seq()) == (
            want.get_srcSystem(), want.get_srcComponent(), want.get_seq())
        assert got.get_msgbuf() == bytearray(raw)
        checked += 1
    assert checked == len(mavlink2.mavlink_map)
