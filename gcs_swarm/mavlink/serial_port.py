"""Open a POSIX serial device in raw non-blocking mode with termios (no pyserial needed)."""

from __future__ import annotations

import os
import sys

if sys.platform != "win32":
    import termios
    import tty


def open_serial(device: str, baud: int) -> int:
    """Open ``device`` at ``baud`` (8N1, raw, no flow control); returns a non-blocking fd.

    OSError if the device cannot be opened or the platform has no termios (Windows: serial is
    unsupported there; use a UDP bridge such as mavlink-router instead). ValueError for a baud
    rate termios does not know.
    """
    if sys.platform == "win32":
        raise OSError("serial links need POSIX termios; not supported on Windows")
    speed = getattr(termios, f"B{baud}", None)
    if speed is None:
        raise ValueError(f"unsupported serial baud rate {baud}")
    fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        attrs = termios.tcgetattr(fd)
        attrs[4] = speed  # ispeed
        attrs[5] = speed  # ospeed
        attrs[2] &= ~(termios.CRTSCTS | termios.PARENB | termios.CSTOPB)
        attrs[2] |= termios.CLOCAL | termios.CREAD | termios.CS8
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
    except (termios.error, OSError) as exc:
        os.close(fd)
        raise OSError(f"cannot configure {device}: {exc}") from exc
    return fd
