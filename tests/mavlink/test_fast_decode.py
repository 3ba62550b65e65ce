"""The parser's generated decoders give exactly what pymavlink's own parser gives, for random
field values of the telemetry the coordinator consumes (zero-truncated MAVLink 2 payloads,
signed packets, MAVLink 1), and its datagram path skips unwanted ids cheaply."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_swarm.mavlink import FrameParser, Packer, SignatureVerifier, SigningKey, mavlink2
from gcs_swarm.mavlink.codec import message_builder
from gcs_swarm.vehicles.proxy import CONSUMED_MESSAGE_IDS

COMMAND_ACK, PARAM_VALUE = 77, 22
TELEMETRY = sorted(CONSUMED_MESSAGE_IDS | {COMMAND_ACK, PARAM_VALUE})
KEY = SigningKey(bytes(range(32)))
NOW_UNIX_S = 1.8e9

_INT_RANGES = {"int8_t": (-(2**7), 2**7 - 1), "uint8_t": (0, 2**8 - 1),
               "int16_t": (-(2**15), 2**15 - 1), "uint16_t": (0, 2**16 - 1),
               "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1)}


def _scalar(ftype: str) -> st.SearchStrategy[object]:
    """Values of one wire type; zeros are frequent so that trailing fields truncate."""
    if ftype == "float":
        values: st.SearchStrategy[object] = st.floats(width=32, allow_nan=False)
    elif ftype == "double":
        values = st.floats(allow_nan=False)
    else:
        lo, hi = _INT_RANGES[ftype]
        values = st.integers(lo, hi)
    return st.one_of(st.just(0), values)


@st.composite
def _message(draw: st.DrawFn, msg_id: int) -> mavlink2.MAVLink_message:
    cls = mavlink2.mavlink_map[msg_id]
    args: list[object] = []
    for k, ftype in enumerate(cls.fieldtypes):
        length = cls.array_lengths[cls.orders[k]]
        if ftype == "char":
            text = draw(st.text(st.characters(min_codepoint=33, max_codepoint=126),
                                max_size=length or 1))
            args.append(text.encode())
        elif length:
            args.append(draw(st.lists(_scalar(ftype), min_size=length, max_size=length)))
        else:
            args.append(draw(_scalar(ftype)))
    return cls(*args)


def _assert_same(got: mavlink2.MAVLink_message | None, want: mavlink2.MAVLink_message) -> None:
    assert got is not None and type(got) is type(want) and got == want
    for name in want.get_fieldnames():
        a, b = getattr(got, name), getattr(want, name)
        assert type(a) is type(b) and a == b, name
    assert vars(got.get_header()) == vars(want.get_header())
    assert got.get_crc() == want.get_crc() and got.get_msgbuf() == want.get_msgbuf()
    assert type(got.get_msgbuf()) is bytearray
    assert got._signed == want._signed and got._link_id == want._link_id


def _reference(signed: bool) -> mavlink2.MAVLink:
    ref = mavlink2.MAVLink(None)
    ref.robust_parsing = False
    if signed:
        ref.signing.secret_key = KEY.secret
        ref.signing.sign_outgoing = False
        ref.signing.timestamp = 0
    return ref


@settings(max_examples=60, deadline=None)
@given(st.data(), st.sampled_from(TELEMETRY), st.booleans(), st.integers(1, 255),
       st.integers(0, 255), st.integers(0, 255))
def test_decoders_equal_pymavlink_for_random_telemetry(
        data: st.DataObject, msg_id: int, signed: bool, sys_id: int, comp_id: int,
        seq: int) -> None:
    msg = data.draw(_message(msg_id))
    packer = Packer(sys_id, comp_id, signing_key=KEY if signed else None,
                    now_unix_s=NOW_UNIX_S, link_id=7)
    packer.mav.seq = seq
    raw = packer.pack(msg)
    verifier = SignatureVerifier(KEY, now_unix_s=lambda: NOW_UNIX_S) if signed else None
    parser = FrameParser(wanted_ids=TELEMETRY, verifier=verifier)
    (frame,) = parser.feed_datagram(raw)
    want = _reference(signed).decode(bytearray(raw))
    _assert_same(frame.msg, want)
    assert frame.signed == signed and frame.raw == raw and frame.seq == seq
    if signed:
        assert frame.msg is not None and frame.msg._link_id == 7
    # the stream path decodes the same bytes to the same message
    (again,) = FrameParser(wanted_ids=TELEMETRY, verifier=SignatureVerifier(
        KEY, now_unix_s=lambda: NOW_UNIX_S) if signed else None).feed(raw)
    _assert_same(again.msg, want)


def test_zero_tails_are_truncated_on_the_wire_and_padded_back() -> None:
    packer = Packer(3, 1)
    msg = mavlink2.MAVLink_local_position_ned_message(1234, 1.5, -2.5, -3.0, 0.0, 0.0, 0.0)
    raw = packer.pack(msg)
    assert raw[1] == 16  # time_boot_ms + x, y, z: the zero velocities are not sent
    (frame,) = FrameParser(wanted_ids={32}).feed_datagram(raw)
    _assert_same(frame.msg, _reference(False).decode(bytearray(raw)))
    assert frame.msg is not None and (frame.msg.vx, frame.msg.vz) == (0.0, 0.0)


def test_mavlink1_packets_decode_as_pymavlink_does() -> None:
    mav1 = mavlink2.MAVLink(None, srcSystem=4, srcComponent=1)
    msg = mav1.sys_status_encode(0x20, 0x20, 0x10000020, 200, 12000, -1, 80, 0, 0, 0, 0, 0, 0)
    raw = bytes(msg.pack(mav1, force_mavlink1=True))
    (frame,) = FrameParser(wanted_ids={1}).feed_datagram(raw)
    _assert_same(frame.msg, _reference(False).decode(bytearray(raw)))


def test_a_longer_payload_from_a_newer_dialect_is_cut_to_the_known_fields() -> None:
    """A sender whose dialect has extension fields we do not know: pymavlink decodes the
    fields it knows and ignores the rest; so do we (no decode error)."""
    cls = mavlink2.MAVLink_extended_sys_state_message
    payload = cls.unpacker.pack(3, 2) + b"\x05\x06"  # two unknown extension bytes
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 9, 5, 1, cls.id, 0)
    crc = mavlink2.x25crc(header[1:] + payload)
    crc.accumulate(bytes((cls.crc_extra,)))
    raw = header + payload + struct.pack("<H", crc.crc)
    parser = FrameParser(wanted_ids={cls.id})
    (frame,) = parser.feed_datagram(raw)
    assert parser.stats.decode_errors == 0
    _assert_same(frame.msg, _reference(False).decode(bytearray(raw)))
    assert frame.msg is not None and (frame.msg.vtol_state, frame.msg.landed_state) == (3, 2)


def _corrupt_crc(raw: bytes) -> bytes:
    return raw[:-2] + bytes((raw[-2] ^ 0xFF, raw[-1]))


def test_datagram_path_passes_unwanted_ids_on_raw_without_their_crc() -> None:
    """A UDP datagram's own checksum covers it: frames nobody decodes are framed by their
    header and kept raw for the tlog; wanted ones are CRC-checked as always, and the stream
    path still checks every known id."""
    packer = Packer(2, 1)
    att = _corrupt_crc(packer.pack(mavlink2.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0)))
    pos = packer.pack(mavlink2.MAVLink_local_position_ned_message(5, 1.0, 2.0, 3.0, 0, 0, 0))
    parser = FrameParser(wanted_ids={32})
    frames = parser.feed_datagram(att + pos)
    assert [(f.msg_id, f.msg is not None) for f in frames] == [(30, False), (32, True)]
    assert frames[0].raw == att and parser.stats.crc_errors == 0
    assert parser.skipped_by_id[30] == 1
    bad_pos = _corrupt_crc(pos)
    assert parser.feed_datagram(bad_pos) == [] and parser.stats.crc_errors >= 1
    stream = FrameParser(wanted_ids={32})
    assert [f.msg_id for f in stream.feed(att + pos)] == [32]  # streams resync on the CRC
    assert stream.stats.crc_errors >= 1


def test_a_false_frame_start_inside_a_datagram_cannot_hide_a_wanted_frame() -> None:
    """Junk that looks like the header of an unwanted id and ends inside the next real frame:
    not where a frame starts, so its CRC is checked, fails, and parsing resyncs."""
    packer = Packer(2, 1)
    pos = packer.pack(mavlink2.MAVLink_local_position_ned_message(5, 1.0, 2.0, 3.0, 0, 0, 0))
    # v2 magic, length 3, id 30 (ATTITUDE, unwanted): 15 bytes claimed, reaching into pos
    junk = bytes((0xFD, 3, 0, 0, 0, 2, 1, 30, 0, 0))
    parser = FrameParser(wanted_ids={32})
    frames = parser.feed_datagram(junk + pos)
    assert [f.msg_id for f in frames] == [32]
    assert frames[0].raw == pos and parser.stats.junk_bytes == len(junk)


@pytest.mark.parametrize("cls", [c for c in mavlink2.mavlink_map.values()
                                 if "char" not in c.fieldtypes])
def test_message_builder_builds_what_the_constructor_builds(cls: type) -> None:
    args = [[k + 1] * cls.array_lengths[cls.orders[j]] if cls.array_lengths[cls.orders[j]]
            else k + 1 for j, k in enumerate(range(len(cls.fieldnames)))]
    got, want = message_builder(cls)(*args), cls(*args)
    assert type(got) is cls and list(vars(got)) == list(vars(want))
    assert {k: v for k, v in vars(got).items() if k != "_header"} == {
        k: v for k, v in vars(want).items() if k != "_header"}
    assert vars(got.get_header()) == vars(want.get_header())
    assert got.get_header() is not want.get_header()
    ref = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    assert bytes(got.pack(ref)) == bytes(want.pack(mavlink2.MAVLink(None, 1, 1)))


def test_message_builder_refuses_messages_with_text_fields() -> None:
    with pytest.raises(ValueError, match="char"):
        message_builder(mavlink2.MAVLink_statustext_message)


_LPN_CLS = mavlink2.MAVLink_local_position_ned_message


@st.composite
def _datagrams(draw: st.DrawFn) -> bytes:
    """Mostly LOCAL_POSITION_NED datagrams (zero tails truncated), some signed, corrupted,
    cut short, doubled, of another id, or MAVLink 1."""
    msg = draw(_message(32))
    kind = draw(st.sampled_from(["plain", "plain", "plain", "signed", "bit flip", "cut",
                                 "two", "other", "v1"]))
    packer = (Packer(draw(st.integers(1, 255)), draw(st.integers(0, 255)),
                     signing_key=KEY, now_unix_s=NOW_UNIX_S)
              if kind == "signed" else Packer(draw(st.integers(1, 255)), 1))
    raw = packer.pack(msg)
    if kind == "bit flip":
        k = draw(st.integers(0, len(raw) - 1))
        raw = raw[:k] + bytes([raw[k] ^ (1 << draw(st.integers(0, 7)))]) + raw[k + 1:]
    elif kind == "cut":
        raw = raw[:draw(st.integers(0, len(raw) - 1))]
    elif kind == "two":
        raw = raw + packer.pack(msg)
    elif kind == "other":
        raw = packer.pack(mavlink2.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    elif kind == "v1":
        mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)
        mav.WIRE_PROTOCOL_VERSION = "1.0"
        raw = bytes(msg.pack(mav, force_mavlink1=True))
    return raw


@settings(max_examples=400, deadline=None)
@given(_datagrams(), st.booleans())
def test_datagram_fields_are_the_decoded_local_position_or_nothing(raw, wanted_only) -> None:
    """The coordinator core's LOCAL_POSITION_NED path: where it answers, feed_datagram gives
    that one packet with the same values and ids and counts it the same; where it does not,
    it left the datagram alone (nothing counted)."""
    wanted = TELEMETRY if wanted_only else None
    fast, slow = FrameParser(wanted_ids=wanted), FrameParser(wanted_ids=wanted)
    got = fast.datagram_fields(raw, 32, _LPN_CLS.unpacker)
    frames = slow.feed_datagram(raw)
    if got is None:
        assert fast.stats == FrameParser().stats  # untouched: the long way follows
        assert not (len(frames) == 1 and frames[0].msg_id == 32 and len(raw) == len(
            frames[0].raw) and raw[0] == 0xFD and raw[2] == 0)
        return
    sys_id, comp_id, values = got
    assert len(frames) == 1 and frames[0].msg is not None
    msg = frames[0].msg
    assert (sys_id, comp_id) == (frames[0].sys_id, frames[0].comp_id)
    assert values == tuple(getattr(msg, name) for name in _LPN_CLS.fieldnames)
    assert fast.stats == slow.stats


def test_datagram_fields_refuse_a_signed_link() -> None:
    raw = Packer(7, 1).pack(_LPN_CLS(5, 1.0, 2.0, 3.0, 0.5, 0.25, 0.0))
    parser = FrameParser(verifier=SignatureVerifier(KEY))
    assert parser.datagram_fields(raw, 32, _LPN_CLS.unpacker) is None
    assert parser.stats.frames == 0
