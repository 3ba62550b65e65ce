"""MAVLink 2 codec: a packer per (system id, component id) and a streaming frame parser.

Bytes in, frames out; no sockets and no clocks (the signing packer takes ``now_unix_s`` once).
The parser frames packets itself (header first), checks the CRC, and fully decodes only the
message ids its consumer asked for; the rest are counted and kept raw (for the tlog), which is
what makes parsing 100+ vehicles' telemetry cheap. The packer frames the setpoint messages
(`FAST_LAYOUTS`) itself when unsigned, which makes sending 100+ vehicles' setpoints cheap.
"""

from __future__ import annotations

import struct
import time
from collections import Counter
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

from .dialect import MAVError, MAVLinkMessage, mavlink2
from .signing import SignatureVerifier, SigningKey, signing_timestamp

_H2 = struct.Struct("<BBBBBBBHB")
_H1 = struct.Struct("<BBBBBB")
_MAGIC_V2 = 0xFD
_MAGIC_V1 = 0xFE
_HEADER_V2 = 10
_HEADER_V1 = 6
_SIG_LEN = 13
_ZEROS = bytes(256)
_CRC_EXTRA: dict[int, bytes] = {
    mid: bytes((cls.crc_extra,)) for mid, cls in mavlink2.mavlink_map.items()
}


def _crc16_slow(data: bytes | memoryview, crc: int) -> int:
    acc = mavlink2.x25crc()
    acc.crc = crc
    acc.accumulate(bytes(data))
    return acc.crc


#: CRC-16/MCRF4XX(data, initial) -> crc; fastcrc when installed (it takes memoryviews).
_crc16_update: Callable[[bytes | memoryview, int], int] = (
    mavlink2.mcrf4xx if mavlink2.mcrf4xx is not None else _crc16_slow
)


class Frame:
    """One MAVLink packet as received.

    ``raw`` the whole packet (header .. CRC .. signature); ``msg`` the decoded pymavlink message,
    or None when the consumer did not ask for this message id.
    """

    __slots__ = ("comp_id", "msg", "msg_id", "raw", "seq", "signed", "sys_id")

    def __init__(
        self,
        raw: bytes,
        msg_id: int,
        sys_id: int,
        comp_id: int,
        seq: int,
        signed: bool,
        msg: MAVLinkMessage | None,
    ) -> None:
        self.raw = raw
        self.msg_id = msg_id
        self.sys_id = sys_id
        self.comp_id = comp_id
        self.seq = seq
        self.signed = signed
        self.msg = msg

    def __repr__(self) -> str:
        name = self.msg.get_type() if self.msg is not None else f"id {self.msg_id}"
        return f"Frame({name} from {self.sys_id}/{self.comp_id} seq {self.seq})"


@dataclass
class ParserStats:
    """Counts of what a parser saw (packets unless named bytes)."""

    frames: int = 0
    decoded: int = 0
    skipped: int = 0
    crc_errors: int = 0
    decode_errors: int = 0
    rejected: int = 0
    junk_bytes: int = 0


class FrameParser:
    """Streaming MAVLink 1/2 frame parser for one link.

    ``wanted_ids``: message ids to decode fully (None = all); other known ids are CRC-checked,
    counted in ``skipped_by_id`` and returned with ``msg=None``. ``verifier``: when set, frames
    that fail it (unsigned, bad signature, replay) are dropped and counted in ``stats.rejected``
    (the verifier keeps the detail). ``keep_undecoded``: return skipped frames too (for a tlog).
    """

    def __init__(
        self,
        *,
        wanted_ids: Collection[int] | None = None,
        verifier: SignatureVerifier | None = None,
        keep_undecoded: bool = True,
    ) -> None:
        self._wanted = None if wanted_ids is None else frozenset(wanted_ids)
        self._verifier = verifier
        self._keep_undecoded = keep_undecoded
        self._buf = bytearray()
        self.stats = ParserStats()
        self.skipped_by_id: Counter[int] = Counter()

    @property
    def verifier(self) -> SignatureVerifier | None:
        """The signature verifier in use (None on an unsigned link)."""
        return self._verifier

    def set_wanted(self, wanted_ids: Collection[int] | None) -> None:
        """Change which message ids are decoded (None = all)."""
        self._wanted = None if wanted_ids is None else frozenset(wanted_ids)

    def feed_datagram(self, data: bytes) -> list[Frame]:
        """Parse one UDP datagram: whole packets only; a truncated tail is dropped."""
        n = len(data)
        if (n >= _HEADER_V2 + 2 and data[0] == _MAGIC_V2 and data[2] == 0
                and n == data[1] + _HEADER_V2 + 2 and self._verifier is None):
            # what PX4 and sim-bridge send: one unsigned MAVLink 2 packet per datagram, the
            # same checks as `_parse` without its loop (anything else goes the long way)
            _, plen, _, cflags, seq, sys_id, comp_id, id_lo, id_hi = _H2.unpack_from(data)
            msg_id = id_lo | (id_hi << 16)
            extra = _CRC_EXTRA.get(msg_id)
            wanted = self._wanted
            if extra is not None and (wanted is None or msg_id in wanted):
                end = _HEADER_V2 + plen
                crc = _crc16_update(extra, _crc16_update(data[1:end], 0xFFFF))
                if crc == data[end] | (data[end + 1] << 8):
                    try:
                        msg = _DECODERS[msg_id](data, _HEADER_V2, plen, seq, sys_id, comp_id,
                                                0, cflags, False)
                    except (MAVError, struct.error, TypeError, ValueError):
                        pass  # counted by the long way
                    else:
                        stats = self.stats
                        stats.frames += 1
                        stats.decoded += 1
                        return [Frame(data, msg_id, sys_id, comp_id, seq, False, msg)]
        out: list[Frame] = []
        used = self._parse(data, out, datagram=True)
        if used < len(data):
            self.stats.junk_bytes += len(data) - used
        return out

    def datagram_fields(self, data: bytes, msg_id: int, unpack: struct.Struct
                        ) -> tuple[int, int, tuple[object, ...]] | None:
        """The usual datagram (one unsigned MAVLink 2 packet, unsigned link) of a wanted
        ``msg_id``, without a message object: (system id, component id, the payload's values
        in wire order by ``unpack``, the message's own payload struct). Counted as a decoded
        frame. None for anything else (the datagram is left for `feed_datagram`)."""
        n = len(data)
        if (n < _HEADER_V2 + 2 or data[0] != _MAGIC_V2 or data[2] != 0 or data[7] != (msg_id & 0xFF)
                or data[8] != ((msg_id >> 8) & 0xFF) or data[9] != (msg_id >> 16)):
            return None
        plen = data[1]
        wanted = self._wanted
        if (n != plen + _HEADER_V2 + 2 or self._verifier is not None
                or (wanted is not None and msg_id not in wanted)):
            return None
        end = _HEADER_V2 + plen
        crc = _crc16_update(_CRC_EXTRA[msg_id], _crc16_update(data[1:end], 0xFFFF))
        if crc != data[end] | (data[end + 1] << 8):
            return None
        size = unpack.size
        values = (unpack.unpack(data[_HEADER_V2:end] + _ZEROS[: size - plen]) if plen < size
                  else unpack.unpack_from(data, _HEADER_V2))
        stats = self.stats
        stats.frames += 1
        stats.decoded += 1
        return data[5], data[6], values

    def feed(self, data: bytes | bytearray) -> list[Frame]:
        """Append bytes from a stream and return every complete frame they finish."""
        if self._buf:
            self._buf += data
            data = bytes(self._buf)
        elif not isinstance(data, bytes):
            data = bytes(data)
        out: list[Frame] = []
        used = self._parse(data, out)
        self._buf = bytearray(data[used:])
        return out

    def _parse(self, data: bytes, out: list[Frame], datagram: bool = False) -> int:
        """Append the frames found in data to out; return how many bytes were consumed.

        ``datagram``: data is one UDP datagram, whose checksum already protects it: a frame
        of an id nobody asked for is then passed on raw without its CRC checked when it ends
        where the datagram does or where the next frame starts (a false start inside junk
        cannot hide a wanted frame that way: that one is CRC-checked as always).
        """
        i = 0
        n = len(data)
        stats = self.stats
        wanted = self._wanted
        verifier = self._verifier
        crc_extra = _CRC_EXTRA
        decoders = _DECODERS
        crc16 = _crc16_update
        frames = decoded = skipped = 0
        try:
            while i < n:
                magic = data[i]
                if magic == _MAGIC_V2:
                    if n - i < _HEADER_V2:
                        break
                    _, plen, iflags, cflags, seq, sys_id, comp_id, id_lo, id_hi = (
                        _H2.unpack_from(data, i))
                    if iflags & ~0x01:
                        stats.junk_bytes += 1
                        i += 1
                        continue
                    signed = iflags == 1
                    hlen = _HEADER_V2
                    total = _HEADER_V2 + plen + 2 + (_SIG_LEN if signed else 0)
                    msg_id = id_lo | (id_hi << 16)
                elif magic == _MAGIC_V1:
                    if n - i < _HEADER_V1:
                        break
                    _, plen, seq, sys_id, comp_id, msg_id = _H1.unpack_from(data, i)
                    signed = False
                    iflags = cflags = 0
                    hlen = _HEADER_V1
                    total = _HEADER_V1 + plen + 2
                else:
                    j = _next_magic(data, i + 1)
                    stats.junk_bytes += j - i
                    i = j
                    continue
                if n - i < total:
                    break
                extra = crc_extra.get(msg_id)
                want = extra is not None and (wanted is None or msg_id in wanted)
                if extra is not None and (
                        want or not datagram or (i + total < n and data[i + total] not in _MAGICS)):
                    crc_end = i + hlen + plen
                    crc = crc16(extra, crc16(data[i + 1 : crc_end], 0xFFFF))
                    if crc != data[crc_end] | (data[crc_end + 1] << 8):
                        # not a packet (or a corrupt one): resynchronise on the next magic byte
                        stats.crc_errors += 1
                        stats.junk_bytes += 1
                        i += 1
                        continue
                raw = data[i : i + total] if (i or total != n) else data
                i += total
                frames += 1
                if verifier is not None and not verifier.check(raw, msg_id):
                    stats.rejected += 1
                    continue
                msg: MAVLinkMessage | None = None
                if want:
                    try:
                        msg = decoders[msg_id](raw, hlen, plen, seq, sys_id, comp_id, iflags,
                                               cflags, signed)
                    except (MAVError, struct.error, TypeError, ValueError):
                        stats.decode_errors += 1
                        continue
                    decoded += 1
                else:
                    skipped += 1
                    self.skipped_by_id[msg_id] += 1
                    if not self._keep_undecoded:
                        continue
                out.append(Frame(raw, msg_id, sys_id, comp_id, seq, signed, msg))
        finally:
            stats.frames += frames
            stats.decoded += decoded
            stats.skipped += skipped
        return i


#: decode(raw, header_len, payload_len, seq, sys_id, comp_id, incompat_flags, compat_flags,
#: signed) -> message, for one CRC-checked packet ``raw`` (see `_make_decoder`)
_Decoder = Callable[[bytes, int, int, int, int, int, int, int, bool], MAVLinkMessage]
_MAGICS = (_MAGIC_V2, _MAGIC_V1)


def _text(value: object) -> object:
    """A char[] field as pymavlink's own decode gives it: text up to the first NUL (str)."""
    if isinstance(value, bytes):
        return value.split(b"\x00", 1)[0].decode("utf-8", "replace")
    return value


def _make_decoder(cls: type[MAVLinkMessage]) -> _Decoder:
    """A `_Decoder` for ``cls``, equal to pymavlink's decode of the same packet, in one
    generated function: unpack the payload (MAVLink 2 trims trailing zero bytes: padded back
    here; a longer payload, from a sender with a newer dialect, is cut to this one's fields as
    pymavlink does), then build the header and assign the attributes in pymavlink's
    constructor order (so instances share its attribute layout), wire order -> field order,
    arrays as lists, char[] as str. No second header parse and CRC (the parser did them), no
    constructor calls (they cost about half of a decode and only assign these attributes).
    The source uses only the dialect's own field names (Python identifiers).
    """
    names = list(cls.fieldnames)
    if not all(name.isidentifier() for name in names):
        raise ValueError(f"field names of {cls.msgname} are not identifiers")
    fmt = cls.unpacker.format
    has_strings = "s" in (fmt if isinstance(fmt, str) else fmt.decode())
    # index of each wire-order field's first value in the unpacked tuple
    starts: list[int] = []
    pos = 0
    for length in cls.lengths:
        starts.append(pos)
        pos += length
    stores = []
    for k, wire in enumerate(cls.orders):
        first, n = starts[wire], cls.lengths[wire]
        if n == 1:
            value = f"_text(t[{first}])" if has_strings else f"t[{first}]"
        else:
            value = f"list(t[{first}:{first + n}])"
        stores.append(f"    m.{names[k]} = {value}\n")
    source = (
        "def decode(raw, hlen, plen, seq, sys_id, comp_id, iflags, cflags, signed):\n"
        "    end = hlen + plen\n"
        "    payload = raw[hlen:end]\n"
        "    if plen < _size:\n"
        "        t = _unpack(payload + _ZEROS[: _size - plen])\n"
        "    else:\n"
        "        t = _unpack_from(raw, hlen)\n"
        "    h = _new(_Header)\n"
        "    h.mlen = plen\n"
        "    h.seq = seq\n"
        "    h.srcSystem = sys_id\n"
        "    h.srcComponent = comp_id\n"
        "    h.msgId = _msg_id\n"
        "    h.incompat_flags = iflags\n"
        "    h.compat_flags = cflags\n"
        "    m = _new(_cls)\n"
        "    m._header = h\n"
        "    m._payload = payload\n"
        "    m._msgbuf = bytearray(raw)\n"
        "    m._crc = raw[end] | (raw[end + 1] << 8)\n"
        "    m._fieldnames = _fieldnames\n"
        "    m._type = _msgname\n"
        "    m._signed = signed\n"
        "    m._link_id = raw[end + 2] if signed else None\n"
        "    m._instances = None\n"
        "    m._instance_field = _instance_field\n"
        "    m._instance_offset = _instance_offset\n"
        f"{''.join(stores)}"
        "    return m\n"
    )
    namespace: dict[str, object] = {
        "_new": object.__new__, "_cls": cls, "_size": cls.unpacker.size,
        "_unpack": cls.unpacker.unpack, "_unpack_from": cls.unpacker.unpack_from,
        "_ZEROS": bytes(256), "_Header": _Header, "_msg_id": cls.id, "_text": _text,
        "_fieldnames": cls.fieldnames, "_msgname": cls.msgname,
        "_instance_field": cls.instance_field, "_instance_offset": cls.instance_offset,
    }
    exec(source, namespace)  # trusted: generated from the dialect's field names only
    decode = namespace["decode"]
    assert callable(decode)
    return decode  # type: ignore[no-any-return]


class _DecoderTable(dict[int, _Decoder]):
    """Message id -> its `_Decoder`, generated on first use."""

    def __missing__(self, msg_id: int) -> _Decoder:
        decoder = self[msg_id] = _make_decoder(mavlink2.mavlink_map[msg_id])
        return decoder


_DECODERS = _DecoderTable()
_Header = mavlink2.MAVLink_header


def _decode(raw: bytes, msg_id: int, v2: bool, signed: bool) -> MAVLinkMessage:
    """Decode a CRC-checked packet into a pymavlink message with its header fields set."""
    end = len(raw) - 2 - (_SIG_LEN if signed else 0)
    if v2:
        return _DECODERS[msg_id](raw, _HEADER_V2, end - _HEADER_V2, raw[4], raw[5], raw[6],
                                 raw[2], raw[3], signed)
    return _DECODERS[msg_id](raw, _HEADER_V1, end - _HEADER_V1, raw[2], raw[3], raw[4], 0, 0,
                             False)


def message_builder(cls: type[MAVLinkMessage]) -> Callable[..., MAVLinkMessage]:
    """``build(*fields)`` equal to ``cls(*fields)`` (same attributes, header and types, in
    the constructor's order), without pymavlink's constructor chain: for messages built many
    at a time (a tick's setpoints). Fields are given in declared order, as to ``cls``.
    ValueError for a message with char[] fields (their constructor converts them)."""
    names = list(cls.fieldnames)
    if not all(name.isidentifier() for name in names):
        raise ValueError(f"field names of {cls.msgname} are not identifiers")
    if "char" in cls.fieldtypes:  # pymavlink's constructor converts char[] to str
        raise ValueError(f"{cls.msgname} has char[] fields: build it with its constructor")
    stores = "".join(f"    m.{name} = {name}\n" for name in names)
    source = (
        f"def build({', '.join(names)}):\n"
        "    h = _new(_Header)\n"
        "    h.mlen = 0\n"
        "    h.seq = 0\n"
        "    h.srcSystem = 0\n"
        "    h.srcComponent = 0\n"
        "    h.msgId = _msg_id\n"
        "    h.incompat_flags = 0\n"
        "    h.compat_flags = 0\n"
        "    m = _new(_cls)\n"
        "    m._header = h\n"
        "    m._payload = None\n"
        "    m._msgbuf = bytearray()\n"
        "    m._crc = None\n"
        "    m._fieldnames = _fieldnames\n"
        "    m._type = _msgname\n"
        "    m._signed = False\n"
        "    m._link_id = None\n"
        "    m._instances = None\n"
        "    m._instance_field = _instance_field\n"
        "    m._instance_offset = _instance_offset\n"
        f"{stores}"
        "    return m\n"
    )
    namespace: dict[str, object] = {
        "_new": object.__new__, "_cls": cls, "_Header": _Header, "_msg_id": cls.id,
        "_fieldnames": cls.fieldnames, "_msgname": cls.msgname,
        "_instance_field": cls.instance_field, "_instance_offset": cls.instance_offset,
    }
    exec(source, namespace)  # trusted: generated from the dialect's field names only
    build = namespace["build"]
    assert callable(build)
    return build  # type: ignore[no-any-return]


def _next_magic(buf: bytes, start: int) -> int:
    """Index of the next MAVLink magic byte at or after start (len(buf) if none)."""
    a = buf.find(_MAGIC_V2, start)
    b = buf.find(_MAGIC_V1, start)
    if a < 0:
        return len(buf) if b < 0 else b
    return a if b < 0 else min(a, b)


class FastLayout:
    """The MAVLink 2 wire layout of one fixed-layout message type, packed without pymavlink.

    ``payload(msg)`` is pymavlink's own payload (wire order: fields sorted by type size, then
    arrays flattened, as ``cls.orders`` says), built by one precompiled ``struct.Struct`` call
    from a generated attribute reader. ``frame`` adds MAVLink 2's trailing-zero truncation,
    the unsigned header and the CRC; the bytes equal ``msg.pack(mav)``'s for an unsigned
    sender (tests/mavlink/test_codec.py compares them).
    """

    __slots__ = ("_dtype", "cls", "crc_extra", "msg_id", "payload", "struct")

    def __init__(self, cls: type[MAVLinkMessage]) -> None:
        if not 0 <= cls.id <= 0xFFFFFF:
            raise ValueError(f"bad message id {cls.id}")
        self.cls = cls
        self.msg_id: int = cls.id
        self.crc_extra = bytes((cls.crc_extra,))
        self.struct: struct.Struct = cls.unpacker
        # cls.orders[k]: wire position of declared field k; lengths/array_lengths: wire order
        by_wire = sorted(range(len(cls.orders)), key=cls.orders.__getitem__)
        reads: list[str] = []
        for w, k in enumerate(by_wire):
            name, n = cls.fieldnames[k], cls.array_lengths[w]
            if not name.isidentifier():
                raise ValueError(f"field name {name!r} of {cls.msgname} is not an identifier")
            if n == 0:
                reads.append(f"m.{name}")
            elif cls.fieldtypes[k] == "char":
                reads.append(f"m.{name}")  # char[n] packs as one "ns" bytes value
            else:
                reads.extend(f"m.{name}[{k}]" for k in range(n))
        source = f"def payload(m):\n    return _pack({', '.join(reads)})\n"
        namespace: dict[str, object] = {"_pack": cls.unpacker.pack}
        exec(source, namespace)  # trusted: generated from the dialect's field names only
        payload = namespace["payload"]
        assert callable(payload)
        self.payload: Callable[[MAVLinkMessage], bytes] = payload
        self._dtype: np.dtype[np.void] | None = None

    @property
    def dtype(self) -> np.dtype[np.void]:
        """`payload_dtype` of the message type (built on first use)."""
        if self._dtype is None:
            self._dtype = payload_dtype(self.cls)
        return self._dtype

    def frame(self, payload: bytes, seq: int, sys_id: int, comp_id: int) -> bytes:
        """One unsigned MAVLink 2 packet around a full-length payload (truncated here)."""
        # MAVLink 2 drops trailing zero bytes but keeps at least one (as pymavlink does)
        body = payload.rstrip(b"\x00") or payload[:1]
        mid = self.msg_id
        header = _H2.pack(_MAGIC_V2, len(body), 0, 0, seq, sys_id, comp_id, mid & 0xFFFF, mid >> 16)
        packet = header + body
        crc = _crc16_update(packet[1:] + self.crc_extra, 0xFFFF)  # one call: cheaper here
        return packet + _CRC_LE.pack(crc)


_CRC_LE = struct.Struct("<H")

_NUMPY_TYPES = {"uint8_t": "u1", "int8_t": "i1", "uint16_t": "<u2", "int16_t": "<i2",
                "uint32_t": "<u4", "int32_t": "<i4", "uint64_t": "<u8", "int64_t": "<i8",
                "float": "<f4", "double": "<f8"}


def payload_dtype(cls: type[MAVLinkMessage]) -> np.dtype[np.void]:
    """The numpy structured dtype of ``cls``'s full-length MAVLink payload: its fields in wire
    order, little-endian, packed (itemsize = the payload size), so that an array of it is N
    payloads back to back. ValueError for a message with char[] fields."""
    by_wire = sorted(range(len(cls.orders)), key=cls.orders.__getitem__)
    fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
    for w, k in enumerate(by_wire):
        name, ctype, n = cls.fieldnames[k], cls.fieldtypes[k], cls.array_lengths[w]
        if ctype not in _NUMPY_TYPES:
            raise ValueError(f"{cls.msgname}.{name} is {ctype}: no fixed numpy layout")
        fields.append((name, _NUMPY_TYPES[ctype], (n,)) if n else (name, _NUMPY_TYPES[ctype]))
    dtype = np.dtype(fields)
    if dtype.itemsize != cls.unpacker.size:
        raise ValueError(f"{cls.msgname}: dtype of {dtype.itemsize} bytes, payload "
                         f"{cls.unpacker.size}")
    return dtype


class PackedMessage:
    """A message whose full-length payload is already packed (wire order), standing for the
    pymavlink message of the same fields: what a batch encoder builds (a tick's setpoints as
    one numpy array, `packed_messages`). `Packer` frames it as it frames `FAST_LAYOUTS` (the
    same bytes as that message's); ``message()`` builds the pymavlink message itself (a
    signing packer uses it)."""

    __slots__ = ("layout", "payload")

    def __init__(self, layout: FastLayout, payload: bytes) -> None:
        self.layout = layout
        self.payload = payload

    def message(self) -> MAVLinkMessage:
        """The pymavlink message with these fields."""
        cls = self.layout.cls
        values = cls.unpacker.unpack(self.payload)
        fields: list[object] = []
        for k in range(len(cls.fieldnames)):  # declared order
            wire = cls.orders[k]
            first = sum(cls.lengths[:wire])
            n = cls.lengths[wire]
            fields.append(values[first] if cls.array_lengths[wire] == 0
                          else list(values[first:first + n]))
        return cls(*fields)

    def get_type(self) -> str:
        """The message name, as pymavlink's ``get_type``."""
        return str(self.layout.cls.msgname)

    def __repr__(self) -> str:
        return f"PackedMessage({self.get_type()}, {len(self.payload)} bytes)"


def packed_messages(cls: type[MAVLinkMessage], rows: npt.NDArray[np.void]) -> list[PackedMessage]:
    """One `PackedMessage` of ``cls`` per row of ``rows`` (an array of `payload_dtype(cls)`)."""
    layout = FAST_LAYOUTS.get(cls) or FastLayout(cls)
    if rows.dtype != layout.dtype:
        raise ValueError(f"rows of {rows.dtype}, not {cls.msgname}'s payload")
    buf = rows.tobytes()
    size = rows.dtype.itemsize
    return [PackedMessage(layout, buf[k:k + size]) for k in range(0, len(buf), size)]


#: what `Packer` packs: a pymavlink message, or one already packed by a batch encoder
Packable: TypeAlias = "MAVLinkMessage | PackedMessage"

#: message types `Packer.pack` encodes itself when unsigned (the coordinator's setpoints)
FAST_LAYOUTS: dict[type[MAVLinkMessage], FastLayout] = {
    cls: FastLayout(cls)
    for cls in (
        mavlink2.MAVLink_set_position_target_local_ned_message,
        mavlink2.MAVLink_set_attitude_target_message,
    )
}


class Packer:
    """Packs messages as one MAVLink 2 (system id, component id) with its sequence numbers.

    With a ``signing_key`` every packet is signed (``link_id``; timestamps start at
    ``now_unix_s`` and increase by one per packet, as pymavlink's signer does). Unsigned,
    the types in `FAST_LAYOUTS` are framed here (same bytes, a fraction of pymavlink's cost);
    then ``msg`` is not updated with its header and buffer as pymavlink's ``pack`` does.
    """

    def __init__(
        self,
        sys_id: int,
        comp_id: int,
        *,
        signing_key: SigningKey | None = None,
        link_id: int = 0,
        now_unix_s: float | None = None,
    ) -> None:
        if not 1 <= sys_id <= 255 or not 0 <= comp_id <= 255:
            raise ValueError(f"bad MAVLink ids sys {sys_id} comp {comp_id}")
        self._mav = mavlink2.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
        self.sys_id = sys_id
        self.comp_id = comp_id
        if signing_key is not None:
            signing = self._mav.signing
            signing.secret_key = signing_key.secret
            signing.link_id = link_id
            signing.sign_outgoing = True
            signing.timestamp = signing_timestamp(time.time() if now_unix_s is None else now_unix_s)
        self._signed = signing_key is not None
        self.packets = 0

    @property
    def mav(self) -> mavlink2.MAVLink:
        """The underlying pymavlink object, for its ``*_encode`` message constructors."""
        return self._mav

    def pack(self, msg: Packable) -> bytes:
        """Encode msg as the next packet of this sender (MAVLink 2, signed if configured)."""
        mav = self._mav
        if isinstance(msg, PackedMessage):
            if self._signed:
                raw = msg.message().pack(mav)
            else:
                raw = msg.layout.frame(msg.payload, mav.seq, self.sys_id, self.comp_id)
            mav.seq = (mav.seq + 1) & 0xFF
            self.packets += 1
            return raw
        layout = None if self._signed else FAST_LAYOUTS.get(type(msg))
        if layout is not None:
            raw = layout.frame(layout.payload(msg), mav.seq, self.sys_id, self.comp_id)
        else:
            raw = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        self.packets += 1
        return raw

    def pack_many(self, msgs: Sequence[Packable]) -> list[bytes]:
        """``[pack(m) for m in msgs]`` (the same bytes and sequence numbers), with the
        unsigned framing of `FAST_LAYOUTS` and `PackedMessage` inlined: a tick's setpoints
        in one call."""
        if self._signed:
            return [self.pack(m) for m in msgs]
        mav = self._mav
        seq, sys_id, comp_id = mav.seq, self.sys_id, self.comp_id
        layouts, h2, crc16, crc_le = FAST_LAYOUTS, _H2.pack, _crc16_update, _CRC_LE.pack
        out: list[bytes] = []
        for msg in msgs:
            if isinstance(msg, PackedMessage):
                layout, payload = msg.layout, msg.payload
            else:
                fast = layouts.get(type(msg))
                if fast is None:
                    mav.seq = seq
                    out.append(msg.pack(mav))
                    seq = (seq + 1) & 0xFF
                    continue
                layout, payload = fast, fast.payload(msg)
            body = payload.rstrip(b"\x00") or payload[:1]  # as FastLayout.frame
            mid = layout.msg_id
            packet = h2(_MAGIC_V2, len(body), 0, 0, seq, sys_id, comp_id, mid & 0xFFFF,
                        mid >> 16) + body
            out.append(packet + crc_le(crc16(packet[1:] + layout.crc_extra, 0xFFFF)))
            seq = (seq + 1) & 0xFF
        mav.seq = seq
        self.packets += len(out)
        return out
