"""Shortest turn-radius-limited paths between two poses (Dubins curves).

A torpedo-shaped AUV flies forward at a speed that cannot go below its minimum, and its
tightest turn has a radius; the shortest path between two poses under those limits is one of
six words of circle (L, R) and straight (S) segments (Dubins 1957). Frame: x = north,
y = east, heading psi from north toward east, so an increasing heading ("L" in the formulas)
is a turn to starboard in the water; the geometry is the same either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleetplan.dubins import mod2pi as _mod2pi
from fleetplan.dubins import words as _candidates

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class DubinsPath:
    start: tuple[float, float, float]   # north, east, heading_rad
    word: str                           # e.g. "LSR"
    params: tuple[float, float, float]  # segment lengths in units of the radius
    radius_m: float

    @property
    def length_m(self) -> float:
        return self.radius_m * sum(self.params)

    def polyline(self, max_turn_deg: float = 15.0) -> np.ndarray:
        """Vertices (north, east) along the path: arcs split every `max_turn_deg`, straights whole."""
        x, y, th = self.start
        pts = [(x, y)]
        r = self.radius_m
        for seg, p in zip(self.word, self.params):
            if p <= 1e-12:
                continue
            if seg == "S":
                x, y = x + r * p * math.cos(th), y + r * p * math.sin(th)
                pts.append((x, y))
                continue
            n = max(1, int(math.ceil(math.degrees(p) / max_turn_deg)))
            sgn = 1.0 if seg == "L" else -1.0
            cx, cy = x - sgn * r * math.sin(th), y + sgn * r * math.cos(th)
            for k in range(1, n + 1):
                a = th + sgn * p * k / n
                pts.append((cx + sgn * r * math.sin(a), cy - sgn * r * math.cos(a)))
            th = th + sgn * p
            x, y = pts[-1]
        return np.array(pts, float)

    def samples(self, max_turn_deg: float = 15.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(poses (n, 3) north, east, heading; per-piece arc length (n-1,); per-piece signed
        curvature side (n-1,): +1 turning to increasing heading, -1 decreasing, 0 straight)."""
        x, y, th = self.start
        poses = [(x, y, th)]
        lengths, sides = [], []
        r = self.radius_m
        for seg, p in zip(self.word, self.params):
            if p <= 1e-12:
                continue
            if seg == "S":
                x, y = x + r * p * math.cos(th), y + r * p * math.sin(th)
                poses.append((x, y, th))
                lengths.append(r * p)
                sides.append(0)
                continue
            n = max(1, int(math.ceil(math.degrees(p) / max_turn_deg)))
            sgn = 1.0 if seg == "L" else -1.0
            cx, cy = x - sgn * r * math.sin(th), y + sgn * r * math.cos(th)
            for k in range(1, n + 1):
                a = th + sgn * p * k / n
                poses.append((cx + sgn * r * math.sin(a), cy - sgn * r * math.cos(a), a))
                lengths.append(r * p / n)
                sides.append(int(sgn))
            th = th + sgn * p
            x, y = poses[-1][0], poses[-1][1]
        return np.array(poses, float), np.array(lengths, float), np.array(sides, int)

    def end_pose(self) -> tuple[float, float, float]:
        x, y, th = self.start
        r = self.radius_m
        for seg, p in zip(self.word, self.params):
            if seg == "S":
                x, y = x + r * p * math.cos(th), y + r * p * math.sin(th)
            else:
                sgn = 1.0 if seg == "L" else -1.0
                cx, cy = x - sgn * r * math.sin(th), y + sgn * r * math.cos(th)
                th = th + sgn * p
                x, y = cx + sgn * r * math.sin(th), cy - sgn * r * math.cos(th)
        return x, y, th


def all_paths(start: tuple[float, float, float], end: tuple[float, float, float],
              radius_m: float) -> list[DubinsPath]:
    """Every Dubins word that really joins the poses, shortest first."""
    x0, y0, th0 = start
    x1, y1, th1 = end
    dx, dy = x1 - x0, y1 - y0
    d = math.hypot(dx, dy) / radius_m
    phi = math.atan2(dy, dx) if d > 1e-12 else 0.0
    alpha, beta = _mod2pi(th0 - phi), _mod2pi(th1 - phi)
    tol = 1e-6 * max(1.0, radius_m) + 1e-6 * math.hypot(dx, dy)
    out = []
    for word, params in _candidates(alpha, beta, d):
        path = DubinsPath(start, word, params, radius_m)
        ex, ey, eth = path.end_pose()
        if math.hypot(ex - x1, ey - y1) <= tol and abs(math.remainder(eth - th1, TWO_PI)) <= 1e-6:
            out.append(path)
    return sorted(out, key=lambda p: p.length_m)


def shortest_path(start: tuple[float, float, float], end: tuple[float, float, float],
                  radius_m: float) -> DubinsPath:
    """Shortest path from pose `start` to pose `end` (north, east, heading_rad) with turns of `radius_m`.

    Every candidate word is integrated and kept only if it really ends at `end`, so the answer
    is checked, not trusted to the closed-form algebra.
    """
    paths = all_paths(start, end, radius_m)
    if not paths:  # pragma: no cover - the six words always cover the plane
        raise ArithmeticError("no Dubins word connects the poses")
    return paths[0]


def polyline_length(points: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T))) if len(points) > 1 else 0.0
