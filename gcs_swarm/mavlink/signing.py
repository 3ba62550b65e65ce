"""MAVLink 2 message signing: keys, timestamps and a verifier with replay protection.

Wire format (MAVLink 2 spec): ``incompat_flags`` bit 0x01 set, then a 13-byte trailer after the
CRC: link_id (1 byte), timestamp (6 bytes little-endian, units of 10 us since
2015-01-01T00:00:00Z), signature = first 6 bytes of
SHA-256(secret_key(32) + header + payload + CRC + link_id + timestamp).

Outgoing packets are signed by pymavlink's own ``MAVLink.signing`` state (see ``codec.Packer``).
Incoming packets are checked here rather than by pymavlink's ``check_signature``, because that
one records a stream's timestamp *before* it checks the signature (one forged packet with a
future timestamp then locks the real sender out) and does not tell replays from bad signatures.
"""

from __future__ import annotations

import hashlib
import hmac
import time
from collections.abc import Callable
from dataclasses import dataclass

#: Seconds from the UNIX epoch to the MAVLink signing epoch (2015-01-01T00:00:00Z).
SIGNING_EPOCH_UNIX_S = 1420070400.0
SIGNATURE_BLOCK_LEN = 13
#: A new stream's first timestamp may lag our clock by at most this much (spec: one minute).
NEW_STREAM_MAX_LAG_S = 60.0
#: Messages PX4 (and the MAVLink spec's recommendation) accept unsigned on a signed link.
DEFAULT_ALLOW_UNSIGNED_IDS = frozenset({109})  # RADIO_STATUS


class SigningKeyError(ValueError):
    """A signing key that is not 32 bytes (64 hex digits)."""


@dataclass(frozen=True)
class SigningKey:
    """A 32-byte MAVLink 2 signing secret."""

    secret: bytes

    def __post_init__(self) -> None:
        if len(self.secret) != 32:
            raise SigningKeyError(f"signing key must be 32 bytes, got {len(self.secret)}")

    @classmethod
    def from_hex(cls, text: str) -> SigningKey:
        """Parse 64 hex digits (the CLI spelling; an optional 0x prefix is allowed)."""
        cleaned = text.strip().removeprefix("0x").removeprefix("0X")
        try:
            secret = bytes.fromhex(cleaned)
        except ValueError:
            raise SigningKeyError(f"signing key is not hexadecimal: {text!r}") from None
        if len(secret) != 32:
            raise SigningKeyError(
                f"signing key must be 64 hex digits (32 bytes), got {len(cleaned)} digits"
            )
        return cls(secret)

    def __repr__(self) -> str:  # never print the secret
        return "SigningKey(<32 bytes>)"


def signing_timestamp(now_unix_s: float) -> int:
    """MAVLink signing timestamp (10 us units since 2015-01-01) for a UNIX time in seconds."""
    return max(0, int((now_unix_s - SIGNING_EPOCH_UNIX_S) * 100_000))


def signature_for(secret: bytes, frame_without_sig: bytes | bytearray | memoryview) -> bytes:
    """The 6-byte signature of a frame whose trailer holds link_id + timestamp (7 bytes)."""
    return hashlib.sha256(secret + bytes(frame_without_sig)).digest()[:6]


@dataclass
class SigningCounters:
    """What a verifier did with incoming packets (packets, not bytes)."""

    accepted: int = 0
    unsigned_accepted: int = 0
    unsigned_rejected: int = 0
    badsig_rejected: int = 0
    replay_rejected: int = 0

    def as_dict(self) -> dict[str, int]:
        """Counters by name (for logs and the shutdown summary)."""
        return dict(self.__dict__)


class SignatureVerifier:
    """Checks signed MAVLink 2 frames and rejects unsigned, badly signed and replayed ones.

    Replay protection keeps the last accepted timestamp per (sys_id, comp_id, link_id) stream;
    a packet is accepted only if its timestamp is strictly newer. A stream seen for the first
    time must not lag the local clock (``now_unix_s()``, or the newest timestamp accepted so far
    if that is later) by more than a minute. State changes only after the signature checked.
    """

    def __init__(
        self,
        key: SigningKey,
        *,
        allow_unsigned_ids: frozenset[int] = DEFAULT_ALLOW_UNSIGNED_IDS,
        now_unix_s: Callable[[], float] = time.time,
    ) -> None:
        self._secret = key.secret
        self._allow_unsigned_ids = allow_unsigned_ids
        self._now_unix_s = now_unix_s
        self._last_ts: dict[tuple[int, int, int], int] = {}
        self._newest_ts = 0
        self.counters = SigningCounters()

    def check(self, frame: bytes | bytearray | memoryview, msg_id: int) -> bool:
        """True if a complete MAVLink frame may be used. Updates the counters.

        MAVLink 1 frames and MAVLink 2 frames without the signed flag count as unsigned.
        """
        signed = frame[0] == 0xFD and frame[2] & 0x01
        if not signed:
            if msg_id in self._allow_unsigned_ids:
                self.counters.unsigned_accepted += 1
                return True
            self.counters.unsigned_rejected += 1
            return False
        if len(frame) < 12 + SIGNATURE_BLOCK_LEN:
            self.counters.badsig_rejected += 1
            return False
        trailer = len(frame) - SIGNATURE_BLOCK_LEN
        expected = hashlib.sha256(self._secret + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(frame[-6:])):
            self.counters.badsig_rejected += 1
            return False
        link_id = frame[trailer]
        timestamp = int.from_bytes(frame[trailer + 1 : trailer + 7], "little")
        stream = (frame[5], frame[6], link_id)
        last = self._last_ts.get(stream)
        if last is None:
            local = max(self._newest_ts, signing_timestamp(self._now_unix_s()))
            if timestamp + int(NEW_STREAM_MAX_LAG_S * 100_000) < local:
                self.counters.replay_rejected += 1
                return False
        elif timestamp <= last:
            self.counters.replay_rejected += 1
            return False
        self._last_ts[stream] = timestamp
        self._newest_ts = max(self._newest_ts, timestamp)
        self.counters.accepted += 1
        return True
