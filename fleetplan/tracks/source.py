"""Reading a track file's bytes and telling its format from its content.

The extension is only a hint: ship tracks arrive renamed (`.txt`, `.log`, `.xml`), so the
content decides and the extension breaks ties when the content says nothing.
"""

from __future__ import annotations

import re
from pathlib import Path

from fleetplan.errors import UserError

FORMATS = ("csv", "nmea", "gpx", "rtz")
_EXT_HINT = {".csv": "csv", ".txt": None, ".nmea": "nmea", ".log": "nmea", ".nmea0183": "nmea",
             ".gpx": "gpx", ".rtz": "rtz", ".xml": None}
# a sentence anywhere on the line, so logger prefixes (timestamps, TAG blocks) do not hide it
NMEA_START = re.compile(r"[$!](?:[A-Z][A-Z0-9]{4,5}|P[A-Z0-9]{2,}),")
_XML_ROOT = re.compile(rb"<(?:[A-Za-z_][\w.-]*:)?([A-Za-z_][\w.-]*)")
_XML_PROLOG = re.compile(rb"<!--.*?-->|<\?.*?\?>|<!DOCTYPE[^>]*>", re.S)


def read_bytes(path: Path) -> bytes:
    """The file's bytes, refusing missing, empty and binary files with a message."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UserError("no such file", path=path) from None
    except IsADirectoryError:
        raise UserError("is a directory, expected a ship track file", path=path) from None
    except OSError as exc:
        raise UserError(f"cannot read file: {exc.strerror or exc}", path=path) from None
    if not raw.strip():
        raise UserError("empty file, expected a ship track (CSV, NMEA 0183, GPX or RTZ)", path=path)
    if is_binary(raw):
        raise UserError("binary file, expected a ship track as text (CSV, NMEA 0183, GPX or RTZ)",
                        path=path)
    return raw


def is_binary(raw: bytes) -> bool:
    head = raw[:65536]
    if b"\x00" in head:
        return True
    control = sum(1 for b in head if b < 32 and b not in (9, 10, 13))
    return control > 0.05 * len(head)


def decode(raw: bytes) -> str:
    # receiver logs carry the odd corrupted byte; such lines then fail their checksum
    return raw.decode("utf-8-sig", errors="replace")


def sniff(raw: bytes, path: Path) -> str:
    """'csv', 'nmea', 'gpx' or 'rtz' from the content (extension as a tie-breaker)."""
    hint = _EXT_HINT.get(path.suffix.lower())
    body = raw.lstrip(b"\xef\xbb\xbf \t\r\n")
    if body.startswith(b"<"):
        # past the declaration, comments and doctype to the root element
        prolog = _XML_PROLOG.sub(b"", body[:65536])
        m = _XML_ROOT.search(prolog)
        root = m.group(1).decode("ascii", "replace").lower() if m else ""
        if root == "gpx":
            return "gpx"
        if root == "route":
            return "rtz"
        if hint in ("gpx", "rtz"):
            return hint
        raise UserError(f"XML file whose root element is <{root}>: expected GPX (<gpx>) or RTZ (<route>)",
                        path=path)
    lines = [ln for ln in decode(body[:65536]).splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")][:200]
    header = {h.strip().strip('"').lower() for h in lines[0].split(",")} if lines else set()
    if {"lat", "lon"} <= header:
        return "csv"
    # a receiver log may open with noise or a banner; a few real sentences settle it
    if any(NMEA_START.search(ln) for ln in lines):
        return "nmea"
    if hint in ("gpx", "rtz"):
        return hint
    if header & {"t", "time", "lat", "lon", "heading_deg", "speed_mps", "latitude", "longitude"}:
        return "csv"  # a CSV, if a wrong one: its reader names what is missing
    first = next((n for n, ln in enumerate(decode(body[:65536]).splitlines(), start=1)
                  if ln.strip() and not ln.lstrip().startswith("#")), None)
    line_no = None if first is None else first + raw[:len(raw) - len(body)].count(b"\n")
    raise UserError("not a ship track: no NMEA 0183 sentences, no CSV header (t or time, lat, lon), "
                    "not GPX or RTZ", path=path, line=line_no)
