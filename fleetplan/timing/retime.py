"""Live re-timing: the ship will reach a gate at a new time; re-time the legs not yet flown.

The dispatcher calls `retime(plan, spec, t_now=..., pass_index=k, t_gate_new=...)` when the
ship's live position says it will be early or late at pass k. Everything before `t_now` is
kept. Pass k and every later pass move by the same delta (the ship's remaining schedule
slips with it); the transits after pass k keep their durations and simply move; the one
transit in progress (or about to start) into pass k is re-timed:

* its committed part - the rest of the transit, or the rest of the loiter lap being flown - is
  time-warped by one factor lambda (every piece's speed divided by lambda), which keeps a rigid
  formation rigid and the vehicles in lock-step;
* the slack left before pass k's run-in is filled with whole laps of a new shared loiter
  circle (radius R, speed v_l), so vehicles never stop and reach the run-in on time, on lane
  and at run-in speed.

The small NLP (lambda, R, v_l; parameters: committed duration, the sum of v^3 dt over the
committed pieces, the slack, the lap count) is built once with `Opti.to_function` and called
warm-started from the current plan, so a re-timing costs milliseconds.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import casadi as ca
import numpy as np

from fleetplan.errors import UserError
from fleetplan.geodesy import ned_to_geodetic
from fleetplan.plan import GridPoint, Plan, VehiclePlan, Waypoint
from fleetplan.spec import FleetSection, SurveySpec
from fleetplan.track import LocalTrack
from fleetplan.timing.energy import power_w
from fleetplan.timing.gaps import plan_layouts
from fleetplan.timing.paths import LAP_FACTOR, loiter_lap
from fleetplan.timing.problem import CHORD, R_MAX_FACTOR, R_MIN_FACTOR, R_REF_FACTOR, SPEED_MARGIN
from fleetplan.timing.schedule import shift_extra_times

_B_TOL_M = 1e-3


@lru_cache(maxsize=16)
def _retime_function(vmin: float, vmax: float, r_turn: float, hotel_w: float, drag_k: float) -> ca.Function:
    """F(D, K3, N, slack, laps, lam_lo, lam_hi, x0) -> (lambda, R, v_l): least-energy warp and loiter."""
    opti = ca.Opti()
    lam, R, vl = opti.variable(), opti.variable(), opti.variable()
    D, K3, N, T, n, lo, hi = (opti.parameter() for _ in range(7))
    fleet = FleetSection(vehicles=("x",), hotel_power_w=hotel_w, drag_k=drag_k)
    # energy of the committed pieces warped by lambda: sum (P_h + k (v/lam)^3) lam dt
    e_commit = N * hotel_w * lam * D + drag_k * K3 / lam ** 2
    lap_t = n * LAP_FACTOR * R / vl
    opti.minimize((e_commit + N * power_w(vl, fleet) * lap_t) / (hotel_w * (T + D) + 1.0))
    opti.subject_to(lam * D + lap_t == T + D)
    opti.subject_to(opti.bounded(lo, lam, hi))
    opti.subject_to(opti.bounded(R_MIN_FACTOR * r_turn, R, R_MAX_FACTOR * r_turn))
    opti.subject_to(opti.bounded(vmin / CHORD, vl, vmax))
    opti.set_initial(lam, 1.0)
    opti.set_initial(R, R_REF_FACTOR * r_turn)
    opti.set_initial(vl, vmin / CHORD)
    opti.solver("ipopt", {"expand": True, "print_time": False, "error_on_fail": False},
                {"print_level": 0, "sb": "yes", "tol": 1e-10, "warm_start_init_point": "yes"})
    return opti.to_function("retime", [D, K3, N, T, n, lo, hi, lam, R, vl], [lam, R, vl])


def _at(w: Waypoint, t: float, speed: float | None = None) -> Waypoint:
    """`w` at time `t` (and speed): built directly, as `dataclasses.replace` is slow in bulk."""
    return Waypoint(t, w.north, w.east, w.depth, w.lat, w.lon, w.speed if speed is None else speed,
                    w.leg, w.pass_index, w.lane)


def _interp_wp(a: Waypoint, b: Waypoint, t: float) -> Waypoint:
    f = 0.0 if b.t <= a.t else (t - a.t) / (b.t - a.t)
    return replace(a, t=t, north=a.north + f * (b.north - a.north), east=a.east + f * (b.east - a.east),
                   depth=a.depth + f * (b.depth - a.depth), lat=a.lat + f * (b.lat - a.lat),
                   lon=a.lon + f * (b.lon - a.lon))


def retime(plan: Plan, spec: SurveySpec, *, t_now: float, pass_index: int, t_gate_new: float) -> Plan:
    """The plan re-timed for the ship reaching pass `pass_index`'s gate at `t_gate_new`.

    Raises `UserError` when the vehicles cannot make the new time (ship too early for the
    top speed) or the new time is past pass k's run-in already begun.
    """
    fleet = spec.fleet
    passes = {p.index: p for p in plan.passes}
    if pass_index not in passes:
        raise UserError(f"no pass {pass_index} in the plan", key="pass")
    delta = float(t_gate_new) - passes[pass_index].t_gate
    vmin, vmax = fleet.speed_mps[0] + SPEED_MARGIN, fleet.speed_mps[2] - SPEED_MARGIN
    later = {p.index for p in plan.passes if p.t_gate >= passes[pass_index].t_gate}
    F = _retime_function(vmin, vmax, fleet.turn_radius_m, fleet.hotel_power_w, fleet.drag_k)

    jobs = []   # per vehicle: (layout, gap, committed waypoints, t_ref, t_c)
    for lay in plan_layouts(plan):
        wps = lay.vehicle.waypoints
        gi = next((i for i, b in enumerate(lay.blocks) if b.pass_index == pass_index), None)
        if gi is None:
            jobs.append((lay, None))
            continue
        b = lay.blocks[gi]
        t_b = wps[b.first].t
        if t_now >= t_b - 1e-9:
            raise UserError(f"{lay.vehicle.name} has already begun pass {pass_index}'s run-in; "
                            f"it can no longer be re-timed", key="t_now")
        start = lay.blocks[gi - 1].last if gi > 0 else 0
        t_ref = max(t_now, wps[start].t)
        B = (wps[b.first].north, wps[b.first].east)
        # the first time after t_ref the vehicle is back on the run-in start: end of the committed part
        passages = [w.t for w in wps[start:b.first + 1]
                    if w.t >= t_ref - 1e-9 and math.hypot(w.north - B[0], w.east - B[1]) < _B_TOL_M]
        t_c = min(passages)
        jobs.append((lay, (gi, start, t_ref, t_c)))

    # one warp and one loiter per group of vehicles in lock-step (the same committed window)
    groups: dict[tuple, list] = {}
    for lay, job in jobs:
        if job is not None:
            gi, start, t_ref, t_c = job
            groups.setdefault((round(t_ref, 3), round(t_c, 3)), []).append((lay, job))
    decisions = {}
    t_b_new = None
    for key, members in groups.items():
        t_ref, t_c = members[0][1][2], members[0][1][3]
        lay0, (gi0, _, _, _) = members[0]
        t_b_old = lay0.vehicle.waypoints[lay0.blocks[gi0].first].t
        t_b_new = t_b_old + delta
        D = t_c - t_ref
        K3, vmax_c, vmin_c = 0.0, 0.0, math.inf
        for lay, (gi, start, _, _) in members:
            for a, b2 in zip(lay.vehicle.waypoints[start:], lay.vehicle.waypoints[start + 1:]):
                lo_t, hi_t = max(a.t, t_ref), min(b2.t, t_c)
                if hi_t > lo_t:
                    K3 += a.speed ** 3 * (hi_t - lo_t)
                    vmax_c, vmin_c = max(vmax_c, a.speed), min(vmin_c, a.speed)
        slack_total = t_b_new - t_ref
        if D > 0:
            lam_lo, lam_hi = vmax_c / vmax, vmin_c / vmin
        else:
            lam_lo = lam_hi = 1.0
        if slack_total < lam_lo * D - 1e-6:
            names = ", ".join(m[0].vehicle.name for m in members)
            raise UserError(f"{names} cannot reach pass {pass_index}'s run-in by t = {t_b_new:.0f} s: "
                            f"the rest of the transit takes {lam_lo * D:.0f} s at the top speed "
                            f"{fleet.speed_mps[2]:g} m/s, {lam_lo * D - slack_total:.0f} s too long",
                            key="t_gate_new")
        slack = slack_total - lam_hi * D
        lap_ref = LAP_FACTOR * R_REF_FACTOR * fleet.turn_radius_m / vmin
        lap_min = LAP_FACTOR * R_MIN_FACTOR * fleet.turn_radius_m / vmax
        laps = 0 if slack <= 1e-9 else max(1, int(math.ceil(slack / lap_ref)))
        if laps and slack_total - laps * lap_min < lam_lo * D:
            laps -= 1
        if laps == 0 and slack_total > lam_hi * D + 1e-6:
            names = ", ".join(m[0].vehicle.name for m in members)
            raise UserError(f"{names} would arrive at pass {pass_index}'s run-in "
                            f"{slack_total - lam_hi * D:.0f} s early even at the minimum speed and "
                            f"cannot fit a loiter lap", key="t_gate_new")
        x_prev = _current_loiter(members, pass_index) or (R_REF_FACTOR * fleet.turn_radius_m, vmin / CHORD)
        if laps == 0:
            lam, R, vl = (slack_total / D if D > 0 else 1.0), 0.0, 0.0
        else:
            # T parameter is the slack beyond the committed duration: lam D + laps * lap = D + T
            out = F(D, K3, len(members), slack_total - D, laps, lam_lo, lam_hi, 1.0, *x_prev)
            lam, R, vl = (float(x) for x in out)
            lap_t = laps * LAP_FACTOR * R / vl
            if not (lam_lo - 1e-6 <= lam <= lam_hi + 1e-6) or abs(lam * D + lap_t - slack_total) > 1e-3:
                raise UserError(f"re-timing pass {pass_index}: no speeds within [{fleet.speed_mps[0]:g}, "
                                f"{fleet.speed_mps[2]:g}] m/s meet t = {t_b_new:.0f} s", key="t_gate_new")
        decisions[key] = (lam, R, vl, laps)

    side = _loiter_side(plan, pass_index)
    vehicles = []
    for lay, job in jobs:
        vehicles.append(_rebuild(lay, job, groups, decisions, delta, later, t_now, side, plan.origin))
    new_passes = tuple(replace(p, t_gate=p.t_gate + delta, extra=shift_extra_times(p.extra, delta))
                       if p.index in later else p for p in plan.passes)
    grid = tuple(GridPoint(g.pass_index, g.lane, g.vehicle, g.x, g.y, g.depth, g.t + delta)
                 if g.pass_index in later else g for g in plan.grid)
    # the ship holds its pass speed from the first run-in of pass k on: shift from there
    starts = [w.t for v in plan.vehicles for w in v.waypoints if w.pass_index == pass_index and w.leg == "run_in"]
    t_window = min(starts + [passes[pass_index].t_gate])
    track = _shift_track(plan.ship_track, t_now, t_window, delta)
    out = replace(plan, vehicles=tuple(vehicles), passes=new_passes, grid=grid, ship_track=track)
    for v in out.vehicles:
        span = v.waypoints[-1].t - v.waypoints[0].t
        if span > fleet.endurance_s + 1e-6:
            raise UserError(f"{v.name} would exceed its endurance of {fleet.endurance_s:g} s "
                            f"({span:.0f} s) if pass {pass_index} moves by {delta:+.0f} s", key="t_gate_new")
    summary = dict(plan.summary)
    summary["retimed"] = {"pass": pass_index, "delta_s": delta, "t_now": t_now}
    return replace(out, summary=summary)


def _current_loiter(members, pass_index) -> tuple[float, float] | None:
    """(radius, speed) of the loiter the group flies now, to warm-start from."""
    lay, (gi, start, _, _) = members[0]
    wps = lay.vehicle.waypoints[start:lay.blocks[gi].first + 1]
    loit = [w for w in wps if w.leg == "loiter"]
    if len(loit) < 3:
        return None
    pts = np.array([[w.north, w.east] for w in loit[:24]])
    r = float(np.mean(np.hypot(*(pts - pts.mean(0)).T)))
    return (max(r, 1e-3), float(loit[0].speed))


def _loiter_side(plan: Plan, pass_index: int) -> int:
    from fleetplan.timing.paths import approach_side
    gaps = [g for lay in plan_layouts(plan) for g in lay.gaps if g.next_pass == pass_index]
    return approach_side(gaps) if gaps else 1


def _rebuild(lay, job, groups, decisions, delta, later, t_now, side, origin) -> VehiclePlan:
    wps = list(lay.vehicle.waypoints)
    if job is None:
        # a vehicle without pass k: only later passes move
        firsts = [lay.vehicle.waypoints[b.first].t for b in lay.blocks if b.pass_index in later]
        shift_from = min(firsts) if firsts else math.inf
        return VehiclePlan(lay.vehicle.name, tuple(_at(w, w.t + delta) if w.t >= shift_from else w
                                                   for w in wps))
    gi, start, t_ref, t_c = job
    key = next(k for k, m in groups.items() if any(x[0] is lay for x in m))
    lam, R, vl, laps = decisions[key]
    b = lay.blocks[gi]
    t_b = wps[b.first].t
    # the waypoint at t_ref (interpolated inside the current leg)
    seg = max(i for i in range(len(wps) - 1) if wps[i].t <= t_ref + 1e-9)
    cur = _interp_wp(wps[seg], wps[seg + 1], t_ref) if wps[seg].t < t_ref - 1e-9 else wps[seg]
    committed = [cur] + [w for w in wps[seg + 1:b.first + 1] if t_ref + 1e-9 < w.t < t_c - 1e-9]
    new: list[Waypoint] = [w for w in wps if w.t < t_ref - 1e-9]
    for w in committed:
        new.append(_at(w, t_ref + lam * (w.t - t_ref), w.speed / lam))
    B = wps[b.first]
    if laps:
        heading = math.atan2(wps[b.first + 1].east - B.east, wps[b.first + 1].north - B.north)
        lap = loiter_lap(B.north, B.east, heading, R, side)
        seg_m = np.hypot(*np.diff(lap, axis=0).T)
        t0 = t_ref + lam * (t_c - t_ref)
        period = float(seg_m.sum() / vl)
        scale = (t_b + delta - t0) / (laps * period)
        lat, lon = ned_to_geodetic(lap[:-1, 0], lap[:-1, 1], origin)
        for k in range(laps):
            tk = t0 + k * period * scale
            for i in range(len(lap) - 1):
                new.append(Waypoint(float(tk), float(lap[i, 0]), float(lap[i, 1]), B.depth, float(lat[i]),
                                    float(lon[i]), float(vl / scale), "loiter"))
                tk += seg_m[i] / vl * scale
    for w in wps[b.first:]:
        new.append(_at(w, w.t + delta))
    return VehiclePlan(lay.vehicle.name, tuple(new))


def _shift_track(track: LocalTrack, t_now: float, t_gate: float, delta: float) -> LocalTrack:
    """The ship reaches pass k delta later: stretch the track between now and the start of the
    pass (`t_gate` here), shift it from there on."""
    t = np.asarray(track.t, float).copy()
    if t_gate <= t_now:
        return track
    m = (t > t_now) & (t < t_gate)
    after = t >= t_gate                      # decided before any time moves
    t[m] = t_now + (t[m] - t_now) * (t_gate + delta - t_now) / (t_gate - t_now)
    t[after] += delta
    keep = np.concatenate([[True], np.diff(t) > 1e-9])
    return LocalTrack(t[keep], np.asarray(track.north)[keep], np.asarray(track.east)[keep],
                      np.asarray(track.heading_deg)[keep],
                      np.asarray(track.speed_mps)[keep] if len(track.speed_mps) == len(keep) else track.speed_mps)
