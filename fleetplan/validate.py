"""The planner checks its own output before anything is written.

Every check works on the plan as a user's tools will read it (waypoints joined by straight
lines at constant speed), not on the planner's intentions, so an optimiser that re-times the
plan is held to the same rules. Each problem is a `Violation` naming the constraint, the
vehicle and the pass (or the transit around it); `refuse` turns the first into a UserError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleetplan.errors import UserError
from fleetplan.formation import lane_offsets
from fleetplan.intercept import ship_frame
from fleetplan.plan import Plan, VehiclePlan
from fleetplan.spec import SurveySpec
from fleetplan.track import LocalTrack

SPEED_TOL_MPS = 1e-3
GRID_TOL_M = 0.25            # a grid point must be this close to where the plan puts the vehicle
TURN_TOL = 0.97              # chords of an arc look slightly tighter than the arc
CORNER_DEV_M = 0.1           # a corner this slight is flown by rounding it


@dataclass(frozen=True)
class Violation:
    constraint: str          # speed, turn radius, separation, area, keep-out, endurance, grid
    vehicle: str
    where: str               # "pass 2", "transit before pass 1", ...
    message: str
    key: str | None = None   # the spec key that sets the limit

    def __str__(self) -> str:
        return f"plan infeasible: {self.constraint}: {self.vehicle}, {self.where}: {self.message}"


def phase(v: VehiclePlan, t: float, n_passes: int) -> str:
    """Which part of the mission a vehicle is in at time t, for messages."""
    w = v.leg_at(t)
    if w.pass_index is not None:
        return f"pass {w.pass_index} ({w.leg})"
    later = [x.pass_index for x in v.waypoints if x.t > t and x.pass_index is not None]
    before = [x.pass_index for x in v.waypoints if x.t <= t and x.pass_index is not None]
    if w.leg in ("calibrate",):
        return f"calibration before pass {later[0] if later else 0}"
    if not before:
        return f"{w.leg} before pass {later[0] if later else 0}"
    if not later:
        return f"{w.leg} after pass {before[-1]}"
    return f"{w.leg} between pass {before[-1]} and pass {later[0]}"


def _arr(v: VehiclePlan):
    a = v.arrays()
    return a["t"], a["north"], a["east"], a["depth"], a["speed"]


def check_speeds(plan: Plan, spec: SurveySpec) -> list[Violation]:
    v_min, _, v_max = spec.fleet.speed_mps
    out = []
    for v in plan.vehicles:
        t, n, e, d, sp = _arr(v)
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            out.append(Violation("timing", v.name, phase(v, t[i], len(plan.passes)),
                                 f"waypoint {i + 1} at t={t[i + 1]:.1f} s is not after waypoint {i}"))
            continue
        dist = np.sqrt(np.diff(n) ** 2 + np.diff(e) ** 2 + np.diff(d) ** 2)
        flown = dist / dt
        bad = np.flatnonzero((flown < v_min - SPEED_TOL_MPS) | (flown > v_max + SPEED_TOL_MPS))
        if len(bad):
            i = int(bad[0])
            out.append(Violation("speed", v.name, phase(v, t[i], len(plan.passes)),
                                 f"{flown[i]:.2f} m/s at t={t[i]:.1f} s is outside [{v_min}, {v_max}] m/s",
                                 key="fleet.speed_mps"))
        mismatch = np.flatnonzero(np.abs(sp[:-1] - flown) > 0.01 + 0.01 * flown)
        if len(mismatch):
            i = int(mismatch[0])
            out.append(Violation("speed", v.name, phase(v, t[i], len(plan.passes)),
                                 f"waypoint {i} says {sp[i]:.2f} m/s but its leg takes {flown[i]:.2f} m/s"))
    return out


def check_turns(plan: Plan, spec: SurveySpec) -> list[Violation]:
    """Every corner of the polyline must be flyable at the turn radius: either the fillet of
    that radius fits inside half of each adjacent leg (so arcs cut into chords pass), or the
    corner is so slight that rounding it strays less than CORNER_DEV_M from the path."""
    r_min = spec.fleet.turn_radius_m
    out = []
    for v in plan.vehicles:
        t, n, e, _, _ = _arr(v)
        dn, de = np.diff(n), np.diff(e)
        L = np.hypot(dn, de)
        keep = L > 0.05
        if keep.sum() < 2:
            continue
        idx = np.flatnonzero(keep)
        hd = np.arctan2(de[idx], dn[idx])
        turn = np.abs((np.diff(hd) + np.pi) % (2 * np.pi) - np.pi)
        half = 0.5 * np.minimum(L[idx][:-1], L[idx][1:])
        tangent = r_min * np.tan(np.minimum(turn, 3.1) / 2)
        dev = r_min * (1 / np.cos(np.minimum(turn, 3.1) / 2) - 1)
        bad = np.flatnonzero((tangent * TURN_TOL > half) & (dev > CORNER_DEV_M))
        if len(bad):
            b = int(bad[0])
            i = int(idx[b + 1])
            r_fit = half[b] / np.tan(turn[b] / 2)
            out.append(Violation("turn radius", v.name, phase(v, t[i], len(plan.passes)),
                                 f"turns through {math.degrees(turn[b]):.0f}° at t={t[i]:.1f} s "
                                 f"on a radius of {r_fit:.1f} m, tighter than {r_min} m",
                                 key="fleet.turn_radius_m"))
    return out


def check_separation(plan: Plan, spec: SurveySpec) -> list[Violation]:
    """Every pair of vehicles under way at the same time, exactly.

    Between consecutive waypoint times of *any* vehicle every vehicle moves in a straight line
    at constant speed, so each pair's relative motion is linear there and its closest approach
    on each interval is the minimum of a quadratic: no time step to choose, nothing missed.
    Vectorised over pairs with numpy, in chunks of intervals.
    """
    sep = spec.fleet.min_separation_m
    vs = plan.vehicles
    if len(vs) < 2:
        return []
    arrs = [v.arrays() for v in vs]
    T = np.unique(np.concatenate([a["t"] for a in arrs]))
    P = np.stack([np.stack([np.interp(T, a["t"], a["north"]), np.interp(T, a["t"], a["east"])], 1)
                  for a in arrs])                                        # (vehicle, time, 2)
    on = np.stack([(T >= a["t"][0]) & (T <= a["t"][-1]) for a in arrs])  # (vehicle, time)
    iu, ju = np.triu_indices(len(vs), 1)
    best = None
    chunk = max(1, int(2_000_000 // len(iu)))
    for k0 in range(0, len(T) - 1, chunk):
        k1 = min(len(T) - 1, k0 + chunk)
        D0 = P[iu, k0:k1] - P[ju, k0:k1]                                  # (pair, interval, 2)
        E = (P[iu, k0 + 1:k1 + 1] - P[ju, k0 + 1:k1 + 1]) - D0
        ee = (E ** 2).sum(-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            s_star = np.where(ee > 0, np.clip(-(D0 * E).sum(-1) / ee, 0.0, 1.0), 0.0)
        dmin = np.sqrt(((D0 + s_star[..., None] * E) ** 2).sum(-1))
        both = on[iu, k0:k1] & on[ju, k0:k1] & on[iu, k0 + 1:k1 + 1] & on[ju, k0 + 1:k1 + 1]
        dmin = np.where(both, dmin, np.inf)
        j = np.unravel_index(np.argmin(dmin), dmin.shape)
        if dmin[j] < sep - 1e-6:
            k = k0 + j[1]
            t = float(T[k] + s_star[j] * (T[k + 1] - T[k]))
            best = (float(dmin[j]), int(iu[j[0]]), int(ju[j[0]]), t)
            break
    if best is None:
        return []
    d, a, b, t = best
    return [Violation("separation", f"{vs[a].name} and {vs[b].name}", phase(vs[a], t, len(plan.passes)),
                      f"{d:.2f} m apart at t={t:.1f} s, closer than {sep} m", key="fleet.min_separation_m")]


def check_area(plan: Plan, spec: SurveySpec, area, keep_out) -> list[Violation]:
    from shapely.geometry import LineString, Point
    out = []
    for v in plan.vehicles:
        t, n, e, _, _ = _arr(v)
        geom = LineString(np.stack([n, e], 1)) if len(n) > 1 else Point(n[0], e[0])
        if area is not None and not area.covers(geom):
            outside = [i for i in range(len(n)) if not area.covers(Point(n[i], e[i]))]
            i = outside[0] if outside else 0
            out.append(Violation("area", v.name, phase(v, t[i], len(plan.passes)),
                                 f"leaves the operating area near t={t[i]:.1f} s "
                                 f"(north {n[i]:.0f} m, east {e[i]:.0f} m)", key="area.polygon"))
        for k, zone in enumerate(keep_out):
            if zone.intersects(geom):
                inside = [i for i in range(len(n) - 1)
                          if zone.intersects(LineString([(n[i], e[i]), (n[i + 1], e[i + 1])]))]
                i = inside[0] if inside else 0
                out.append(Violation("keep-out", v.name, phase(v, t[i], len(plan.passes)),
                                     f"enters keep-out zone {k + 1} near t={t[i]:.1f} s",
                                     key=f"area.keep_out[{k}]"))
    return out


def check_endurance(plan: Plan, spec: SurveySpec) -> list[Violation]:
    out = []
    for v in plan.vehicles:
        dur = v.waypoints[-1].t - v.waypoints[0].t
        if dur > spec.fleet.endurance_s + 1e-6:
            out.append(Violation("endurance", v.name, "the whole mission",
                                 f"{dur:.0f} s under way, more than the {spec.fleet.endurance_s:.0f} s "
                                 f"it can do", key="fleet.endurance_s"))
    return out


def check_grid(plan: Plan, spec: SurveySpec, track: LocalTrack) -> list[Violation]:
    """Each grid point is where the plan puts its vehicle relative to the real ship, on a measure
    leg, at depth, on its lane within tolerance."""
    s = spec.survey
    y_nom = lane_offsets(s.lanes, s.lane_spacing_m)
    by_vehicle: dict[str, list] = {}
    for g in plan.grid:
        by_vehicle.setdefault(g.vehicle, []).append(g)
    out = []
    for name, pts in by_vehicle.items():
        v = plan.vehicle(name)
        t = np.array([g.t for g in pts])
        gx = np.array([g.x for g in pts])
        gy = np.array([g.y for g in pts])
        n, e, d = v.position_at(t)
        x, y = ship_frame(track, t, n, e)
        err = np.hypot(x - gx, y - gy)
        i = int(np.argmax(err))
        if err[i] > GRID_TOL_M:
            out.append(Violation("grid", name, f"pass {pts[i].pass_index}",
                                 f"grid point x={gx[i]:.1f} y={gy[i]:.1f} is {err[i]:.2f} m from where "
                                 f"the plan puts the vehicle at t={t[i]:.1f} s"))
        lane_dev = np.abs(y - y_nom[np.array([g.lane for g in pts])])
        i = int(np.argmax(lane_dev))
        if lane_dev[i] > s.position_tolerance_m:
            out.append(Violation("grid", name, f"pass {pts[i].pass_index}",
                                 f"lane {pts[i].lane} strays {lane_dev[i]:.2f} m from its offset at "
                                 f"x={gx[i]:.0f} m (the ship's track is not straight enough there)",
                                 key="survey.position_tolerance_m"))
        dd = np.abs(d - s.depth_m)
        if np.max(dd) > s.depth_tolerance_m:
            i = int(np.argmax(dd))
            out.append(Violation("grid", name, f"pass {pts[i].pass_index}",
                                 f"depth {d[i]:.1f} m at a grid point, not {s.depth_m} m",
                                 key="survey.depth_tolerance_m"))
        wt = np.array([w.t for w in v.waypoints])
        k = np.clip(np.searchsorted(wt, t, side="right") - 1, 0, len(wt) - 1)
        for j in np.unique(k):
            w = v.waypoints[int(j)]
            on = np.flatnonzero(k == j)
            g = pts[int(on[0])]
            wrong = [pts[int(i)] for i in on if pts[int(i)].pass_index != w.pass_index
                     or pts[int(i)].lane != w.lane]
            if w.leg != "measure" or wrong:
                g = wrong[0] if wrong else g
                out.append(Violation("grid", name, f"pass {g.pass_index}",
                                     f"grid point at t={g.t:.1f} s falls on a '{w.leg}' leg "
                                     f"(pass {w.pass_index}, lane {w.lane}), not the measure leg "
                                     f"of pass {g.pass_index}, lane {g.lane}"))
                break
    return out


def validate(plan: Plan, spec: SurveySpec, track: LocalTrack | None, *, area=None, keep_out=(),
             separation: bool = True) -> list[Violation]:
    """All violations, cheapest checks first."""
    out = check_speeds(plan, spec)
    out += check_turns(plan, spec)
    out += check_endurance(plan, spec)
    out += check_grid(plan, spec, plan.ship_track if track is None else track)
    out += check_area(plan, spec, area, keep_out)
    if separation:
        out += check_separation(plan, spec)
    return out


def refuse(violations: list[Violation], spec: SurveySpec) -> None:
    if violations:
        v = violations[0]
        more = f" (and {len(violations) - 1} more problem{'s' if len(violations) > 2 else ''})" \
            if len(violations) > 1 else ""
        raise UserError(str(v) + more, path=spec.source or None, key=v.key)
