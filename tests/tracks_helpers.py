"""Small helpers for the track reader tests: where the copied real files are, NMEA checksums."""

from __future__ import annotations

from functools import reduce
from pathlib import Path

TRACKS = Path(__file__).resolve().parent / "data" / "tracks"


def nmea(body: str) -> str:
    """A sentence with its checksum: `nmea("GPGGA,...")` -> `$GPGGA,...*hh`."""
    checksum = reduce(lambda a, c: a ^ ord(c), body, 0)
    return f"${body}*{checksum:02X}"
