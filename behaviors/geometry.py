"""Point lists and polygons in MOOS's string forms (lib_geometry's XYFormatUtils), local x/y metres.

Accepted: `x1,y1:x2,y2:...`, `pts={x,y:x,y}`, `{x,y:...}`, `x=3,y=4`, `radial:: x=, y=, radius=,
pts=` (and `format=radial, ...`), `format=lawnmower, x=, y=, width=, height=, lane_width=,
rows=north-south|east-west, degs=, startx=, starty=`, `ellipse:: x=, y=, major=, minor=, pts=`.
"""

from __future__ import annotations

import math

import numpy as np

from behaviors.blackboard import is_number


def _kv(text: str) -> dict[str, str]:
    out = {}
    for part in text.split(","):
        if "=" in part:
            k, v = part.split("=", 1)
            out[k.strip().lower()] = v.strip()
    return out


def _num(d: dict, key: str, default: float | None = None) -> float:
    if key in d:
        if not is_number(d[key]):
            raise ValueError(f"'{key}' must be a number, got '{d[key]}'")
        return float(d[key])
    if default is None:
        raise ValueError(f"missing '{key}='")
    return default


def parse_points(text: str) -> list[tuple[float, float]]:
    """A list of (x, y) from any accepted form; raises ValueError on anything else."""
    t = text.strip()
    if "$(" in t:
        raise ValueError(f"'{t}' holds an unexpanded nsplug macro")
    low = t.lower()
    for prefix in ("radial::", "ellipse::", "lawnmower::"):
        if low.startswith(prefix):
            t = f"format={prefix[:-2]}, " + t[len(prefix):]
            low = t.lower()
            break
    if low.startswith("format="):
        d = _kv(t)
        fmt = d.get("format", "").lower()
        if fmt == "radial":
            return _radial(_num(d, "x"), _num(d, "y"), _num(d, "radius"), int(_num(d, "pts", 8)))
        if fmt == "ellipse":
            return _ellipse(d)
        if fmt == "lawnmower":
            return _lawnmower(d)
        if fmt == "bowtie":
            return _bowtie(d)
        raise ValueError(f"unsupported point format '{fmt}' (supported: radial, ellipse, lawnmower, bowtie)")
    if "{" in t and "}" in t:
        # `pts={x,y:x,y}, label=...` and friends: the braces hold the vertices
        t = t[t.index("{") + 1:t.index("}")]
    elif low.startswith("pts="):
        t = t[4:].strip()
    if low.startswith("x=") or ", y=" in low or ",y=" in low:
        d = _kv(t)
        return [(_num(d, "x"), _num(d, "y"))]
    pts = []
    for chunk in t.split(":"):
        chunk = chunk.strip()
        if not chunk:
            continue
        parts = [c.strip() for c in chunk.split(",")]
        if len(parts) < 2 or not is_number(parts[0]) or not is_number(parts[1]):
            raise ValueError(f"'{chunk}' is not an x,y point")
        pts.append((float(parts[0]), float(parts[1])))
    if not pts:
        raise ValueError("no points")
    return pts


def parse_point(text: str) -> tuple[float, float]:
    pts = parse_points(text)
    if len(pts) != 1:
        raise ValueError(f"expected one point, got {len(pts)}")
    return pts[0]


def _radial(x: float, y: float, r: float, n: int) -> list[tuple[float, float]]:
    n = max(3, n)
    return [(x + r * math.cos(2 * math.pi * i / n), y + r * math.sin(2 * math.pi * i / n)) for i in range(n)]


def _ellipse(d: dict) -> list[tuple[float, float]]:
    x, y = _num(d, "x"), _num(d, "y")
    a, b = _num(d, "major") / 2, _num(d, "minor") / 2
    n = int(_num(d, "pts", 12))
    deg = math.radians(_num(d, "degs", 0.0))
    out = []
    for i in range(n):
        t = 2 * math.pi * i / n
        ex, ey = a * math.cos(t), b * math.sin(t)
        out.append((x + ex * math.cos(deg) - ey * math.sin(deg), y + ex * math.sin(deg) + ey * math.cos(deg)))
    return out


def _lawnmower(d: dict) -> list[tuple[float, float]]:
    """Boustrophedon lanes inside a width x height box about (x, y), rotated by degs."""
    x, y = _num(d, "x"), _num(d, "y")
    w, h = _num(d, "width"), _num(d, "height")
    lw = _num(d, "lane_width")
    if lw <= 0:
        raise ValueError("lane_width must be positive")
    rows = d.get("rows", "north-south").lower()
    deg = math.radians(_num(d, "degs", 0.0))
    pts = []
    if rows.startswith("n") or rows.startswith("s"):
        n = max(1, int(math.floor(w / lw)) + 1)
        for i in range(n):
            px = -w / 2 + min(i * lw, w)
            ys = (h / 2, -h / 2) if i % 2 == 0 else (-h / 2, h / 2)
            pts += [(px, ys[0]), (px, ys[1])]
    else:
        n = max(1, int(math.floor(h / lw)) + 1)
        for i in range(n):
            py = h / 2 - min(i * lw, h)
            xs = (-w / 2, w / 2) if i % 2 == 0 else (w / 2, -w / 2)
            pts += [(xs[0], py), (xs[1], py)]
    # MOOS rotates clockwise by degs (compass sense)
    c, s = math.cos(deg), math.sin(deg)
    return [(x + px * c + py * s, y - px * s + py * c) for px, py in pts]


_BOWTIE_ORDER = {"ne": (8, 7, 5, 1, 2, 9, 10, 6, 4, 3), "nw": (9, 10, 6, 4, 3, 8, 7, 5, 1, 2),
                 "se": (2, 1, 5, 7, 8, 3, 4, 6, 10, 9), "sw": (3, 4, 6, 10, 9, 2, 1, 5, 7, 8)}


def _bowtie(d: dict) -> list[tuple[float, float]]:
    """Two triangles meeting at (x, y): top and bottom edges at +-height/2, waists wid1..wid3."""
    x, y, h = _num(d, "x"), _num(d, "y"), _num(d, "height")
    w1, w2, w3 = _num(d, "wid1"), _num(d, "wid2"), _num(d, "wid3")
    top, bot = y + h / 2, y - h / 2
    v = {1: (x - w2, top), 2: (x - w1, top), 3: (x + w1, top), 4: (x + w2, top), 5: (x - w3, y),
         6: (x + w3, y), 7: (x - w2, bot), 8: (x - w1, bot), 9: (x + w1, bot), 10: (x + w2, bot)}
    case = "ne"
    if "startx" in d and "starty" in d:
        ang = math.degrees(math.atan2(_num(d, "startx") - x, _num(d, "starty") - y)) % 360
        case = ("ne", "se", "sw", "nw")[int(ang // 90) % 4]
    return [v[i] for i in _BOWTIE_ORDER[case]]


def points_text(pts) -> str:
    from behaviors.blackboard import format_value
    return ":".join(f"{format_value(float(px))},{format_value(float(py))}" for px, py in pts)


class Polygon:
    """A simple polygon with a vectorised containment test."""

    def __init__(self, pts) -> None:
        if len(pts) < 3:
            raise ValueError("a polygon needs at least three vertices")
        self.pts = [(float(a), float(b)) for a, b in pts]
        arr = np.asarray(self.pts)
        self._x, self._y = arr[:, 0], arr[:, 1]
        self._x2, self._y2 = np.roll(self._x, -1), np.roll(self._y, -1)

    def contains(self, x: float, y: float) -> bool:
        """Even-odd ray cast; a point on an edge counts as inside (MOOS's contains is inclusive).
        Plain Python: op regions have a handful of vertices, where numpy's call overhead dominates."""
        inside = False
        pts = self.pts
        x0, y0 = pts[-1]
        for x1, y1 in pts:
            if (y0 > y) != (y1 > y):
                xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
                if x < xi:
                    inside = not inside
            x0, y0 = x1, y1
        return inside or self.dist_to_edge(x, y) < 1e-9

    def dist_to_edge(self, x: float, y: float) -> float:
        dx, dy = self._x2 - self._x, self._y2 - self._y
        L2 = dx * dx + dy * dy
        t = np.clip(((x - self._x) * dx + (y - self._y) * dy) / np.where(L2 > 0, L2, 1), 0, 1)
        px, py = self._x + t * dx, self._y + t * dy
        return float(np.min(np.hypot(px - x, py - y)))

    def centroid(self) -> tuple[float, float]:
        return float(np.mean(self._x)), float(np.mean(self._y))

    def is_clockwise(self) -> bool:
        area2 = float(np.sum(self._x * self._y2 - self._x2 * self._y))
        return area2 < 0


def perp_point_on_line(x1, y1, x2, y2, px, py) -> tuple[float, float]:
    """Foot of the perpendicular from (px, py) on the infinite line through the two points."""
    dx, dy = x2 - x1, y2 - y1
    L2 = dx * dx + dy * dy
    if L2 == 0:
        return x1, y1
    t = ((px - x1) * dx + (py - y1) * dy) / L2
    return x1 + t * dx, y1 + t * dy


def project(x, y, bearing_deg, dist) -> tuple[float, float]:
    b = math.radians(bearing_deg)
    return x + dist * math.sin(b), y + dist * math.cos(b)
