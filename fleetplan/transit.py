"""Feasible transits and loiters: Dubins paths, the rigid formation, assembly and dispersal.

A torpedo-shaped AUV cannot hover, stop or turn tighter than its turn radius, so every path
here is made of straight lines and circular arcs (Dubins paths: the shortest such curve between
two poses) flown at speeds inside [min, max]; slack time is absorbed by whole loiter circles
and by flying a little slower or faster, never by stopping.

Between passes the formation moves as one rigid body: a centre path of radius `rho` (large
enough that the inner vehicle still turns no tighter than its own radius and that inner and
outer vehicles stay inside the speed range), with every vehicle at its fixed lateral slot q.
Vehicles in a rigid body keep their distances, so no two paths cross and separation between
passes equals the lane spacing. The formation assembles after launch: vehicles leave the
launch point one after another and fly their own Dubins paths to their slots, arriving
together; at the end it disperses the same way in reverse to the recovery point.

Arcs become waypoints: a chord every few degrees, fine enough that the chord never strays more
than `SAGITTA_M` from the arc.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fleetplan.dubins import mod2pi, words

SAGITTA_M = 0.25
MAX_STEP_RAD = math.radians(15.0)
TWO_PI = 2.0 * math.pi


# ----------------------------------------------------------------------------- poses, segments

@dataclass(frozen=True)
class Pose:
    n: float
    e: float
    theta: float   # heading, rad, clockwise from north

    def ahead(self, d: float) -> "Pose":
        return Pose(self.n + d * math.cos(self.theta), self.e + d * math.sin(self.theta), self.theta)

    def side(self, q: float) -> tuple[float, float]:
        """The point q to starboard."""
        return self.n - q * math.sin(self.theta), self.e + q * math.cos(self.theta)


@dataclass(frozen=True)
class Segment:
    kind: str            # 'S' straight, 'L' left turn (heading decreasing), 'R' right turn
    length: float        # m along the path flown by the reference point
    radius: float = 0.0  # of arcs
    leg: str = "transit"
    pass_index: int | None = None
    speed: float = 0.0   # m/s of the reference point; filled by timing


def advance(p: Pose, seg: Segment, s: float) -> Pose:
    """The pose s metres into a segment that starts at p."""
    if seg.kind == "S":
        return p.ahead(s)
    r = seg.radius
    sgn = 1.0 if seg.kind == "R" else -1.0
    # centre of turn to starboard for a right turn, port for a left
    cn, ce = p.side(sgn * r)
    th = p.theta + sgn * s / r
    # position = centre - sgn*r*starboard(th)
    return Pose(cn + sgn * r * math.sin(th), ce - sgn * r * math.cos(th), th)


def path_end(p: Pose, segs: Sequence[Segment]) -> Pose:
    for seg in segs:
        p = advance(p, seg, seg.length)
    return p


# ----------------------------------------------------------------------------- Dubins

def dubins(a: Pose, b: Pose, r: float) -> list[list[Segment]]:
    """Every Dubins path from pose a to pose b with turn radius r, shortest first.

    Each candidate is checked by flying it: a word whose end misses b is dropped, so a
    formula slip can never produce a path that goes somewhere else.
    """
    # math frame: x east, y north, yaw counter-clockwise from east
    dx, dy = b.e - a.e, b.n - a.n
    D = math.hypot(dx, dy)
    d = D / r
    th = math.atan2(dy, dx) if D > 1e-12 else 0.0
    yaw_a, yaw_b = math.pi / 2 - a.theta, math.pi / 2 - b.theta
    alpha, beta = mod2pi(yaw_a - th), mod2pi(yaw_b - th)
    cands = []
    for word, (t, p, q) in words(alpha, beta, d):
        segs = []
        for kind, length in zip(word, (t, p, q)):
            L = length * r
            if L < 1e-9:
                continue
            # math-frame L (counter-clockwise) is a left turn in NED too
            segs.append(Segment("S", L) if kind == "S" else Segment(kind, L, radius=r))
        end = path_end(a, segs)
        err_pos = math.hypot(end.n - b.n, end.e - b.e)
        err_th = abs((end.theta - b.theta + math.pi) % TWO_PI - math.pi)
        if err_pos < 1e-6 * max(1.0, D) + 1e-6 and err_th < 1e-6:
            cands.append(segs)
    cands.sort(key=lambda segs: sum(s.length for s in segs))
    return cands


def circle(r: float, side: str, leg: str, pass_index: int | None = None) -> Segment:
    """One full loiter circle from and back to the current pose ('L' or 'R')."""
    return Segment(side, TWO_PI * r, radius=r, leg=leg, pass_index=pass_index)


def relabel(segs: Sequence[Segment], leg: str, pass_index: int | None = None) -> list[Segment]:
    return [Segment(s.kind, s.length, s.radius, leg, pass_index, s.speed) for s in segs]


# ----------------------------------------------------------------------------- timing

def length_split(segs: Sequence[Segment]) -> tuple[float, float]:
    ls = sum(s.length for s in segs if s.kind == "S")
    return ls, sum(s.length for s in segs if s.kind != "S")


def fit_time(segs: Sequence[Segment], lap: float, T: float, cruise: float,
             straight_range: tuple[float, float], arc_range: tuple[float, float]
             ) -> tuple[int, float, float] | None:
    """(laps, straight speed, arc speed) that fly `segs` plus whole laps of length `lap` in T s.

    Speeds are cruise (clipped into each range) scaled by one factor; whole laps absorb what
    speed cannot. None when even the fastest flight takes longer than T.
    """
    Ls, La = length_split(segs)
    s_lo, s_hi = straight_range
    a_lo, a_hi = arc_range
    a_nom = float(np.clip(cruise, a_lo, a_hi))

    def time(lam: float, n: int) -> float:
        t = 0.0
        if Ls > 0:
            t += Ls / float(np.clip(lam * cruise, s_lo, s_hi))
        if La + n * lap > 0:
            t += (La + n * lap) / float(np.clip(lam * a_nom, a_lo, a_hi))
        return t

    if time(1e9, 0) > T + 1e-9:
        return None
    slack = T - time(1.0, 0)
    n0 = max(0, int(math.floor(slack * a_nom / lap))) if lap > 0 else 0
    best = None
    for n in sorted({max(0, n0 - 1), n0, n0 + 1, n0 + 2}):
        if not (time(1e9, n) <= T + 1e-9 and T <= time(1e-9, n) + 1e-9):
            continue
        lo, hi = 1e-6, 1e6
        for _ in range(200):
            mid = math.sqrt(lo * hi)
            if time(mid, n) > T:
                lo = mid
            else:
                hi = mid
            if hi / lo < 1 + 1e-13:
                break
        lam = math.sqrt(lo * hi)
        score = abs(math.log(lam))
        if best is None or score < best[0]:
            best = (score, n, lam)
    if best is None:
        return None
    _, n, lam = best
    return n, float(np.clip(lam * cruise, s_lo, s_hi)), float(np.clip(lam * a_nom, a_lo, a_hi))


def with_speeds(segs: Sequence[Segment], v_straight: float, v_arc: float) -> list[Segment]:
    return [Segment(s.kind, s.length, s.radius, s.leg, s.pass_index,
                    v_straight if s.kind == "S" else v_arc) for s in segs]


# ----------------------------------------------------------------------------- sampling

@dataclass(frozen=True, eq=False)
class Samples:
    """Reference-point poses at waypoint times; labels name the leg starting at each sample."""
    t: np.ndarray
    n: np.ndarray
    e: np.ndarray
    theta: np.ndarray
    leg: list
    pass_index: list

    def offset(self, q: float) -> tuple[np.ndarray, np.ndarray]:
        """World (north, east) of the point at lateral slot q (starboard of travel)."""
        return self.n - q * np.sin(self.theta), self.e + q * np.cos(self.theta)


def arc_steps(sweep: float, r_max: float) -> int:
    step = min(MAX_STEP_RAD, 2.0 * math.acos(max(-1.0, 1.0 - SAGITTA_M / max(r_max, 1e-9))))
    return max(1, int(math.ceil(abs(sweep) / step - 1e-9)))


def sample(start: Pose, t0: float, segs: Sequence[Segment], r_outer: float = 0.0) -> tuple[Samples, Pose, float]:
    """Waypoints along `segs` (each with its speed) from `start` at t0: (samples, end pose, end time).

    `r_outer` is how far the widest vehicle sits from the reference point, so arcs are cut
    finely enough for it too. The end pose is not included (the next leg starts there).
    """
    t, n, e, th, leg, pidx = [], [], [], [], [], []
    p, now = start, t0
    for seg in segs:
        if seg.length <= 1e-9:
            continue
        k = 1 if seg.kind == "S" else arc_steps(seg.length / seg.radius, seg.radius + r_outer)
        ds = seg.length / k
        for j in range(k):
            q = advance(p, seg, j * ds)
            t.append(now + j * ds / seg.speed)
            n.append(q.n)
            e.append(q.e)
            th.append(q.theta)
            leg.append(seg.leg)
            pidx.append(seg.pass_index)
        p = advance(p, seg, seg.length)
        now += seg.length / seg.speed
    return (Samples(np.array(t), np.array(n), np.array(e), np.array(th), leg, pidx), p, now)


# ----------------------------------------------------------------------------- area checks

def swept(samples_list: Sequence[Samples], end: Pose, half_width: float):
    """The area the formation sweeps along its centre samples (a shapely geometry, (n, e))."""
    from shapely.geometry import LineString, Point
    pts = []
    for s in samples_list:
        pts.extend(zip(s.n.tolist(), s.e.tolist()))
    pts.append((end.n, end.e))
    geom = LineString(pts) if len(pts) > 1 else Point(pts[0])
    return geom.buffer(max(half_width, 0.5), quad_segs=4)


def clear_of(geom, area, keep_out) -> bool:
    if area is not None and not area.covers(geom):
        return False
    return not any(k.intersects(geom) for k in keep_out)
