"""Closest approach between every pair of vehicles of a plan, for lazy separation constraints.

Positions are sampled on a common clock and, between two samples, relative motion is taken
as straight, so the closest approach inside each interval is found in closed form rather than
missed between samples. A vehicle counts only while deployed (first to last waypoint): before
launch and after recovery it is on deck, not in the water.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetplan.plan import Plan


@dataclass(frozen=True)
class Conflict:
    a: str
    b: str
    t: float           # time of closest approach
    distance_m: float


def _positions(plan: Plan, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, T, 2) positions and (V, T) deployed mask."""
    pos = np.empty((len(plan.vehicles), len(t), 2))
    live = np.zeros((len(plan.vehicles), len(t)), bool)
    for i, v in enumerate(plan.vehicles):
        a = v.arrays()
        pos[i, :, 0] = np.interp(t, a["t"], a["north"])
        pos[i, :, 1] = np.interp(t, a["t"], a["east"])
        live[i] = (t >= a["t"][0]) & (t <= a["t"][-1])
    return pos, live


def conflicts(plan: Plan, min_separation_m: float, *, dt_s: float = 1.0, chunk: int = 2000,
              coarse_dt_s: float = 10.0, window: tuple[float, float] | None = None) -> list[Conflict]:
    """The worst approach of each pair of vehicles that comes closer than `min_separation_m`.

    A coarse pass (every `coarse_dt_s`) keeps only the pairs that ever come within reach (the
    separation plus what two vehicles at top speed close in one coarse step); the fine pass
    looks at those pairs alone.
    """
    vs = [v for v in plan.vehicles if len(v.waypoints) >= 2]
    if len(vs) < 2:
        return []
    t0 = min(v.waypoints[0].t for v in vs)
    t1 = max(v.waypoints[-1].t for v in vs)
    if window is not None:
        t0, t1 = max(t0, window[0]), min(t1, window[1])
        if t1 <= t0:
            return []
    sub = Plan(plan.epoch, plan.origin, plan.ship_track, plan.passes, tuple(vs), plan.grid)
    ia, ib = np.triu_indices(len(vs), 1)
    vmax = max(float(np.max(v.arrays()["speed"])) for v in vs)
    reach = min_separation_m + 2.0 * vmax * coarse_dt_s
    tc = np.arange(t0, t1 + coarse_dt_s, coarse_dt_s)
    pos, live = _positions(sub, tc)
    near = np.zeros(len(ia), bool)
    for s in range(0, len(tc), chunk):
        r = pos[ia, s:s + chunk] - pos[ib, s:s + chunk]
        d = np.hypot(r[..., 0], r[..., 1])
        ok = live[ia, s:s + chunk] & live[ib, s:s + chunk]
        near |= np.any(ok & (d < reach), axis=1)
    ia, ib = ia[near], ib[near]
    if len(ia) == 0:
        return []
    t = np.arange(t0, t1 + dt_s, dt_s)
    worst = np.full(len(ia), np.inf)
    worst_t = np.zeros(len(ia))
    for s in range(0, len(t) - 1, chunk):
        tt = t[s:s + chunk + 1]
        pos, live = _positions(sub, tt)
        r = pos[ia] - pos[ib]                       # (P, T, 2)
        ok = live[ia] & live[ib]
        r0, r1 = r[:, :-1], r[:, 1:]
        dr = r1 - r0
        den = np.sum(dr * dr, axis=2)
        u = np.where(den > 1e-12, -np.sum(r0 * dr, axis=2) / np.maximum(den, 1e-12), 0.0)
        u = np.clip(u, 0.0, 1.0)
        d = np.hypot(*(r0 + u[..., None] * dr).transpose(2, 0, 1))
        d = np.where(ok[:, :-1] & ok[:, 1:], d, np.inf)
        k = np.argmin(d, axis=1)
        dk = d[np.arange(len(ia)), k]
        better = dk < worst
        worst[better] = dk[better]
        worst_t[better] = tt[k[better]] + u[np.arange(len(ia)), k][better] * dt_s
    out = [Conflict(vs[a].name, vs[b].name, float(tc_), float(dv))
           for a, b, dv, tc_ in zip(ia, ib, worst, worst_t) if dv < min_separation_m]
    return sorted(out, key=lambda c: c.distance_m)
