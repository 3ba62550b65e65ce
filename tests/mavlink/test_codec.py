"""Codec: packer/parser round trips against pymavlink, streaming, resync, fast path."""

from __future__ import annotations

import pytest

from gcs_swarm.mavlink import FAST_CRC, FrameParser, Packer, mavlink2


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
