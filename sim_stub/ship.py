"""The ship: follows a planned track (a LocalTrack), optionally perturbed, as a pure function of t.

Perturbations a real ship has: late or early at a pass (the schedule slips by D seconds over a
ramp, so the ship slows or hurries by at most ~20 %), a speed error (time runs at 1+e along the
track), and wander (a smooth lateral offset and heading wobble from helm and sea). The
transponders ride at lever arms in the ship frame. What the ship *reports* (its GPS and gyro)
is the truth plus noise; vehicles and logs only ever see the report.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from fleetplan.track import LocalTrack

try:   # np.interp's own compiled core: the same numbers without the wrapper's per-call checks
    from numpy._core.multiarray import interp as _interp   # (the world asks thousands of times)
except ImportError:  # pragma: no cover - another numpy layout
    _interp = np.interp


FEW_TIMES = 4     # up to this many times, `Ship.state` works in floats (`Ship.states_of`)


@dataclass(frozen=True)
class Lateness:
    t_gate: float     # the pass's planned gate time
    late_s: float     # > 0 late, < 0 early

    def delay(self, t: np.ndarray) -> np.ndarray:
        ramp = max(300.0, 5.0 * abs(self.late_s))
        start = self.t_gate - ramp - 60.0
        return self.late_s * np.clip((t - start) / ramp, 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class Ship:
    track: LocalTrack
    transponders: tuple[dict, ...] = ()          # {id, x, y, z} ship frame, m
    lateness: tuple[Lateness, ...] = ()
    speed_error: float = 0.0
    wander_m: float = 0.0
    wander_period_s: float = 300.0
    heading_wobble_deg: float = 0.0
    phases: np.ndarray = field(default_factory=lambda: np.zeros(6))
    length_m: float = 60.0

    def __post_init__(self) -> None:
        # unwrapped once: LocalTrack.at unwraps on every call, and the world asks thousands of times
        object.__setattr__(self, "_h_unwrapped", np.unwrap(np.radians(self.track.heading_deg)))
        object.__setattr__(self, "_ends", (self._end_velocity(0), self._end_velocity(-1)))
        tr = self.track
        object.__setattr__(self, "_span", (tr.t[0], tr.t[-1]) if len(tr.t) else (np.nan, np.nan))
        # what `state` reads at every call, gathered once (the world asks ~4 times per tick)
        object.__setattr__(self, "_rate", 1.0 + self.speed_error)
        object.__setattr__(self, "_xy", (tr.t, tr.north, tr.east, self._h_unwrapped))
        # `states_of` (plain floats) covers a ship on its track without lateness or wander, on
        # strictly increasing times (where bisect finds the knot np.interp's search finds)
        plain = (not self.lateness and not self.wander_m and not self.heading_wobble_deg and len(tr.t) >= 2
                 and bool(np.all(np.diff(np.asarray(tr.t, float)) > 0.0)))
        object.__setattr__(self, "_lists", tuple(np.asarray(a, float).tolist() for a in self._xy) if plain else None)

    def _end_velocity(self, end: int) -> tuple[float, float]:
        """(v_north, v_east) the ship keeps beyond one end of its track: along the end's heading
        at the end's speed (the track's speed column, else from its first or last 10 s)."""
        tr = self.track
        if len(tr.t) < 2:
            return 0.0, 0.0
        h = float(self._h_unwrapped[end])
        if len(tr.speed_mps) == len(tr.t) and np.isfinite(tr.speed_mps[end]):
            v = float(tr.speed_mps[end])
        else:
            t_end = float(tr.t[end])
            t_in = t_end + 10.0 if end == 0 else t_end - 10.0
            t_in = min(max(t_in, float(tr.t[0])), float(tr.t[-1]))
            dn = float(np.interp(t_in, tr.t, tr.north) - tr.north[end])
            de = float(np.interp(t_in, tr.t, tr.east) - tr.east[end])
            v = math.hypot(dn, de) / max(abs(t_in - t_end), 1e-9)
        return v * math.cos(h), v * math.sin(h)

    def _track_time(self, t: np.ndarray) -> np.ndarray:
        t_first = self._span[0]
        tau = t_first + (t - t_first) * self._rate
        for late in self.lateness:
            tau = tau - late.delay(t)
        return tau

    def state(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """True (north, east, heading_rad) of the reference point at times t."""
        if type(t) is not np.ndarray or t.dtype != np.float64 or t.ndim != 1:
            t = np.atleast_1d(np.asarray(t, float))
        if 0 < len(t) <= FEW_TIMES and self._lists is not None:
            # a few times (a report, a compass sample, a message's end): plain floats, the same numbers
            n, e, h = self.states_of(t.tolist())
            return np.array(n), np.array(e), np.array(h)
        t_first, t_last = self._span
        tau = self._track_time(t) if self.lateness else t_first + (t - t_first) * self._rate
        tt, tn, te, th = self._xy
        n, e, h = _interp(tau, tt, tn), _interp(tau, tt, te), _interp(tau, tt, th)
        # beyond its track the ship holds its end heading and speed (it was under way before
        # the track starts and stays so after it ends): no standstill, no jump to speed
        # (before the start on the clock itself: lateness and speed error act along the track)
        before, after = t - t_first, tau - t_last
        if np.minimum.reduce(before) < 0.0:      # before.min(), without its Python wrapper
            dt = np.minimum(before, 0.0)
            n, e = n + dt * self._ends[0][0], e + dt * self._ends[0][1]
        if np.maximum.reduce(after) > 0.0:
            dt = np.maximum(after, 0.0)
            n, e = n + dt * self._ends[1][0], e + dt * self._ends[1][1]
        if self.wander_m:
            w = 2 * np.pi / self.wander_period_s
            off = self.wander_m * (0.7 * np.sin(w * t + self.phases[0]) + 0.3 * np.sin(2.7 * w * t + self.phases[1]))
            n = n - off * np.sin(h)
            e = e + off * np.cos(h)
        if self.heading_wobble_deg:
            w = 2 * np.pi / 40.0
            h = h + np.radians(self.heading_wobble_deg) * (0.6 * np.sin(w * t + self.phases[2])
                                                          + 0.4 * np.sin(2.3 * w * t + self.phases[3]))
        return n, e, h

    @property
    def has_plain_states(self) -> bool:
        """Whether `states_of` applies (no lateness, wander or heading wobble)."""
        return self._lists is not None

    def states_of(self, ts: list[float]) -> tuple[list[float], list[float], list[float]]:
        """`state(np.array(ts))` as lists of floats, for a ship with `has_plain_states`: the same
        IEEE operations in the same order, element by element (np.interp's formula and its
        special cases included), without a dozen numpy calls on a three-element array; the
        world's ranging asks this for the ship's transponders at every ping."""
        tt, tn, te, th = self._lists
        t_first, t_last = tt[0], tt[-1]      # floats: numpy scalars would make every step a numpy call
        rate = self._rate
        ns, es, hs, before, after = [], [], [], [], []
        for t in ts:
            b = t - t_first
            tau = t_first + b * rate
            n, e, h = _interp3(tau, tt, tn, te, th)
            ns.append(n), es.append(e), hs.append(h), before.append(b), after.append(tau - t_last)
        # as `state`: the whole batch moves on when any of it is beyond an end (min/max of a
        # batch with a NaN in it is NaN, which compares false)
        if min(before) < 0.0 and not any(b != b for b in before):
            vn, ve = self._ends[0]
            dts = [b if b < 0.0 else 0.0 for b in before]
            ns = [n + dt * vn for n, dt in zip(ns, dts)]
            es = [e + dt * ve for e, dt in zip(es, dts)]
        if max(after) > 0.0 and not any(a != a for a in after):
            vn, ve = self._ends[1]
            dts = [a if a > 0.0 else 0.0 for a in after]
            ns = [n + dt * vn for n, dt in zip(ns, dts)]
            es = [e + dt * ve for e, dt in zip(es, dts)]
        return ns, es, hs

    def speed_mps(self, t) -> np.ndarray:
        """True speed over ground at times t (central difference over 1 s)."""
        t = np.atleast_1d(np.asarray(t, float))
        n1, e1, _ = self.state(t + 0.5)
        n0, e0, _ = self.state(t - 0.5)
        return np.hypot(n1 - n0, e1 - e0)

    def transponder_ned(self, t, index: int) -> np.ndarray:
        """(M,3) NED position of transponder `index` at times t."""
        n, e, h = self.state(t)
        tp = self.transponders[index]
        x, y, z = float(tp["x"]), float(tp["y"]), float(tp.get("z", 2.0))
        c, s = np.cos(h), np.sin(h)
        return np.column_stack([n + c * x - s * y, e + s * x + c * y, np.full_like(n, z)])

    @property
    def t_span(self) -> tuple[float, float]:
        return float(self.track.t[0]), float(self.track.t[-1])


def _interp3(x: float, xp: list, f1: list, f2: list, f3: list) -> tuple[float, float, float]:
    """np.interp(x, xp, f) for three f on the same strictly increasing xp, as numpy's compiled
    loop computes it: ends held, a knot's own value at a knot, else slope * (x - xp[j]) + f[j]
    (from the right-hand knot if that is NaN, f[j] if both are NaN and f[j] == f[j+1])."""
    last = len(xp) - 1
    if x != x:
        return x, x, x
    if x > xp[last]:
        return f1[last], f2[last], f3[last]
    if x < xp[0]:
        return f1[0], f2[0], f3[0]
    j = bisect_right(xp, x) - 1
    if j == last or xp[j] == x:
        return f1[j], f2[j], f3[j]
    x0, x1 = xp[j], xp[j + 1]
    span = x1 - x0
    out = []
    for f in (f1, f2, f3):
        y0, y1 = f[j], f[j + 1]
        slope = (y1 - y0) / span
        v = slope * (x - x0) + y0
        if v != v:
            v = slope * (x - x1) + y1
            if v != v and y0 == y1:
                v = y0
        out.append(v)
    return out[0], out[1], out[2]


def straight_track(north0: float, east0: float, heading_deg: float, speed_mps: float,
                   t0: float, t1: float) -> LocalTrack:
    """A ship on a straight line at constant speed (for worlds without a plan)."""
    t = np.array([t0, t1], float)
    h = np.radians(heading_deg)
    d = speed_mps * (t - t0)
    return LocalTrack(t=t, north=north0 + d * np.cos(h), east=east0 + d * np.sin(h),
                      heading_deg=np.full(2, heading_deg % 360.0), speed_mps=np.full(2, speed_mps))
