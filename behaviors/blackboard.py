"""The helm's blackboard: named MOOS-style variables (a number or a string each) with post times.

Like MOOS's InfoBuffer, a variable holds either a float or a string; booleans are posted as the
strings "true"/"false" as MOOS users expect (`condition = DEPLOY = true`).  Posts keep a sequence
number so a behaviour can read every value posted to its `updates` variable since it last looked,
not only the latest one.  Contacts (other vehicles' reports) are kept in a small ledger beside it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

Value = "float | str"

NAV_VARS = ("NAV_X", "NAV_Y", "NAV_DEPTH", "NAV_HEADING", "NAV_SPEED", "NAV_LAT", "NAV_LONG")


def is_number(text: str) -> bool:
    """MOOS's isNumber: a plain decimal number (no nan/inf words, no hex)."""
    t = text.strip()
    if not t or t.lower() in ("nan", "inf", "-inf", "+inf", "infinity", "-infinity"):
        return False
    try:
        float(t)
    except ValueError:
        return False
    return True


def auto_value(text: str):
    """A value from .bhv text as MOOS's VarDataPair "auto" types it: numbers become floats."""
    t = text.strip()
    if len(t) >= 2 and t[0] == '"' and t[-1] == '"':
        return t[1:-1]
    return float(t) if is_number(t) else t


def format_value(value) -> str:
    if isinstance(value, float):
        return repr(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    return str(value)


@dataclass(frozen=True)
class Contact:
    """Another vehicle's latest report, in the local frame (x east, y north, metres)."""
    name: str
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float
    depth_m: float = 0.0
    time_s: float = 0.0

    def at(self, time_s: float) -> tuple[float, float]:
        """Dead-reckoned position at `time_s` (straight line at the reported speed)."""
        dt = max(0.0, time_s - self.time_s)
        h = math.radians(self.heading_deg)
        return self.x_m + self.speed_mps * dt * math.sin(h), self.y_m + self.speed_mps * dt * math.cos(h)


def parse_node_report(text: str, time_s: float) -> Contact | None:
    """A MOOS NODE_REPORT string (`NAME=henry,X=1,Y=2,SPD=1,HDG=90,DEP=0,TIME=...`) or None."""
    fields = {}
    for part in text.split(","):
        if "=" in part:
            k, v = part.split("=", 1)
            fields[k.strip().upper()] = v.strip()
    try:
        name = fields["NAME"]
        x, y = float(fields["X"]), float(fields["Y"])
    except (KeyError, ValueError):
        return None

    def num(key, default=0.0):
        try:
            return float(fields.get(key, default))
        except ValueError:
            return default

    return Contact(name, x, y, num("HDG"), num("SPD"), num("DEP"), time_s)


class Blackboard:
    """Variables by name; each post records the helm time and a sequence number."""

    __slots__ = ("_vals", "_times", "_hist", "_seq", "time_s", "contacts", "ownship")

    def __init__(self, ownship: str = "") -> None:
        self._vals: dict[str, object] = {}
        self._times: dict[str, float] = {}
        self._hist: dict[str, deque] = {}
        self._seq = 0
        self.time_s = 0.0
        self.contacts: dict[str, Contact] = {}
        self.ownship = ownship

    # -- posting ---------------------------------------------------------------------------
    def post(self, var: str, value, time_s: float | None = None) -> None:
        tv = type(value)
        if tv is float or tv is str:      # most posts: kept as they are (what the tests below give)
            pass
        elif isinstance(value, bool):
            value = "true" if value else "false"
        elif isinstance(value, (int, float)):
            value = float(value)
        else:
            value = str(value)
        self._vals[var] = value
        self._times[var] = self.time_s if time_s is None else time_s
        self._seq += 1
        hist = self._hist.get(var)
        if hist is not None:
            hist.append((self._seq, value))
        if var == "NODE_REPORT" and isinstance(value, str):
            c = parse_node_report(value, self._times[var])
            if c is not None and c.name.lower() != self.ownship.lower():
                self.contacts[c.name] = c

    def update(self, values: dict) -> None:
        for k, v in values.items():
            self.post(k, v)

    def set_nav(self, x_m: float, y_m: float, heading_deg: float, speed_mps: float,
                depth_m: float = 0.0) -> None:
        """The vehicle's navigation solution (MOOS frame: x east, y north; compass heading)."""
        self.post("NAV_X", x_m)
        self.post("NAV_Y", y_m)
        self.post("NAV_HEADING", heading_deg % 360.0)
        self.post("NAV_SPEED", speed_mps)
        self.post("NAV_DEPTH", depth_m)

    def set_contact(self, name: str, x_m: float, y_m: float, heading_deg: float,
                    speed_mps: float, depth_m: float = 0.0, time_s: float | None = None) -> None:
        self.contacts[name] = Contact(name, x_m, y_m, heading_deg, speed_mps, depth_m,
                                      self.time_s if time_s is None else time_s)

    # -- reading ---------------------------------------------------------------------------
    def has(self, var: str) -> bool:
        return var in self._vals

    def get(self, var: str, default=None):
        return self._vals.get(var, default)

    def num(self, var: str, default: float | None = None) -> float | None:
        """A numeric value; a numeric string counts (as MOOS's getBufferDoubleVal)."""
        v = self._vals.get(var)
        if v is None:
            return default
        if isinstance(v, float):
            return v
        return float(v) if is_number(v) else default

    def text(self, var: str, default: str = "") -> str:
        v = self._vals.get(var)
        if v is None:
            return default
        return format_value(v) if isinstance(v, float) else v

    def post_time(self, var: str) -> float | None:
        return self._times.get(var)

    def watch(self, var: str) -> None:
        """Keep every post to `var` (for behaviours' `updates` variables)."""
        if var not in self._hist:
            self._hist[var] = deque(maxlen=64)

    def posts_since(self, var: str, seq: int) -> tuple[list, int]:
        """Values posted to a watched `var` after sequence number `seq`, and the newest seq."""
        hist = self._hist.get(var)
        if not hist:
            return [], seq
        out = [v for s, v in hist if s > seq]
        return out, hist[-1][0]

    def items(self):
        return self._vals.items()

    def snapshot(self) -> dict:
        return dict(self._vals)
