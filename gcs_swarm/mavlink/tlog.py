"""Telemetry log (.tlog) writer: per packet an 8-byte big-endian UNIX timestamp in
microseconds, then the raw packet; readable by ``pymavlink.mavutil.mavlink_connection``,
MAVExplorer and QGroundControl."""

from __future__ import annotations

import struct
import time
from pathlib import Path
from types import TracebackType

_TS = struct.Struct(">Q")


class TlogWriter:
    """Appends packets to a .tlog file (buffered; ``close`` or the context manager flushes)."""

    def __init__(self, path: str | Path, *, buffer_bytes: int = 1 << 16) -> None:
        self.path = Path(path)
        self._file = self.path.open("wb", buffering=buffer_bytes)
        self.packets = 0

    def write(self, raw: bytes, now_unix_s: float | None = None) -> None:
        """Record one packet, stamped ``now_unix_s`` (defaults to the wall clock: tlogs use
        UNIX time)."""
        t = time.time() if now_unix_s is None else now_unix_s
        self._file.write(_TS.pack(int(t * 1e6)) + raw)
        self.packets += 1

    def flush(self) -> None:
        """Push buffered packets to the OS."""
        self._file.flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
