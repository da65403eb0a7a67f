"""Where the plan's pieces are on the water (local NED), for the map exports."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetplan.exports.legs import segments
from fleetplan.plan import Plan


@dataclass(frozen=True)
class Lane:
    pass_index: int
    lane: int
    vehicle: str
    north: tuple[float, ...]      # the vehicle's measure leg(s), start to end
    east: tuple[float, ...]
    depth_m: float
    t_start: float
    t_end: float


def grid_ned(plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """(north, east) of each grid point: the ship-frame (x fwd, y stbd) point about the ship's
    reference point at the time it is measured."""
    if not plan.grid:
        return np.zeros(0), np.zeros(0)
    t = np.array([g.t for g in plan.grid])
    x = np.array([g.x for g in plan.grid])
    y = np.array([g.y for g in plan.grid])
    n_s, e_s, h_deg = plan.ship_track.at(t)
    h = np.radians(h_deg)
    return n_s + x * np.cos(h) - y * np.sin(h), e_s + x * np.sin(h) + y * np.cos(h)


def gate(plan: Plan, pass_index: int) -> tuple[float, float, float]:
    """(north, east, heading_deg) of the ship's reference point at the pass's gate time."""
    p = next(p for p in plan.passes if p.index == pass_index)
    n, e, h = plan.ship_track.at([p.t_gate])
    return float(n[0]), float(e[0]), float(h[0])


def measure_window(plan: Plan, pass_index: int) -> tuple[float, float] | None:
    """First and last time a grid point of the pass is measured (or its measure legs flown)."""
    ts = [g.t for g in plan.grid if g.pass_index == pass_index]
    if not ts:
        ts = [t for ln in lanes(plan) if ln.pass_index == pass_index for t in (ln.t_start, ln.t_end)]
    return (min(ts), max(ts)) if ts else None


def ship_span(plan: Plan, pass_index: int) -> tuple[np.ndarray, np.ndarray]:
    """The ship's reference point over the pass's measure window (the measured span of its run)."""
    w = measure_window(plan, pass_index)
    if w is None:
        return np.zeros(0), np.zeros(0)
    tr = plan.ship_track
    inside = (tr.t > w[0]) & (tr.t < w[1])
    t = np.concatenate([[w[0]], tr.t[inside], [w[1]]])
    n, e, _ = tr.at(t)
    return n, e


def lanes(plan: Plan) -> list[Lane]:
    """Each vehicle's measure leg on each pass: the lane as flown through the grid."""
    out = []
    for v in plan.vehicles:
        runs: dict[tuple[int, int], list] = {}
        for s in segments(v):
            if s.kind != "measure" or s.start.pass_index is None:
                continue
            runs.setdefault((s.start.pass_index, s.start.lane if s.start.lane is not None else -1),
                            []).append(s)
        for (p, lane), segs in sorted(runs.items()):
            north = [segs[0].start.north] + [s.end.north for s in segs]
            east = [segs[0].start.east] + [s.end.east for s in segs]
            out.append(Lane(p, lane, v.name, tuple(north), tuple(east), segs[0].start.depth,
                            segs[0].start.t, segs[-1].end.t))
    return out
