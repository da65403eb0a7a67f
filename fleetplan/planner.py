"""The survey planner: a ship track and a survey spec in, a whole-formation Plan out.

    plan = make_plan(track, spec)                  # optimised timing when fleetplan.timing exists
    plan = make_plan(track, spec, optimise=False)  # the closed-form plan

Steps (docs/planning.md explains each): find the passes on the ship's track (passes.py);
assign vehicles to lanes (formation.py); fit each pass's lines to the real track and time
every grid point (intercept.py); join launch, calibration, passes and recovery with feasible
rigid-formation transits and loiters (transit.py); check everything (validate.py). A plan that
cannot be made feasible is a UserError naming the constraint, the vehicle and the pass.
"""

from __future__ import annotations

import dataclasses
import math
from datetime import timedelta

import numpy as np

from fleetplan.errors import UserError
from fleetplan.formation import Formation, assign_lanes
from fleetplan.geodesy import Origin, geodetic_to_ned, ned_to_geodetic
from fleetplan.intercept import PassGeometry, need_s, plan_pass, run_in_m
from fleetplan.passes import find_passes
from fleetplan.plan import GridPoint, Pass, Plan, VehiclePlan, Waypoint
from fleetplan.spec import SurveySpec
from fleetplan.track import LocalTrack, ShipTrack
from fleetplan.transit import (Pose, Samples, Segment, circle, clear_of, dubins, fit_time, relabel,
                               sample, swept, with_speeds)
from fleetplan import validate as checks

DIVE_SLOPE = math.tan(math.radians(10.0))   # vehicles dive and surface on a 10° glide
CAL_STEP_S = 30.0                           # calibration moved earlier in these steps to clear the ship
CAL_MAX_SHIFT_S = 1800.0


def _origin(spec: SurveySpec, track: ShipTrack) -> Origin:
    if spec.survey.centre is not None:
        return Origin(spec.survey.centre.lat, spec.survey.centre.lon)
    if spec.fleet.launch is not None:
        return Origin(spec.fleet.launch.lat, spec.fleet.launch.lon)
    return Origin(float(np.mean(track.lat)), float(np.mean(track.lon)))


def _polygons(spec: SurveySpec, origin: Origin):
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    def poly(pts, key):
        n, e, _ = geodetic_to_ned([p.lat for p in pts], [p.lon for p in pts], origin)
        geom = Polygon(np.stack([n, e], 1))
        if not geom.is_valid:
            raise UserError(f"not a simple polygon ({explain_validity(geom)})",
                            path=spec.source or None, key=key)
        return geom

    area = poly(spec.area.polygon, "area.polygon") if len(spec.area.polygon) >= 3 else None
    keep = [poly(k, f"area.keep_out[{i}]") for i, k in enumerate(spec.area.keep_out) if len(k) >= 3]
    return area, keep


def _pass_pose(g: PassGeometry, t: float) -> Pose:
    c = g.centre_at(t)
    return Pose(float(c[0]), float(c[1]), g.heading_rad)


def _pass_samples(g: PassGeometry) -> Samples:
    ts = np.array([g.t_run_in, g.t_measure, g.t_run_out])
    c = g.centre_at(ts)
    return Samples(ts, c[:, 0], c[:, 1], np.full(3, g.heading_rad),
                   ["run_in", "measure", "run_out"], [g.index] * 3)


def _check_pass_area(g: PassGeometry, form: Formation, area, keep_out, spec: SurveySpec) -> None:
    samples = _pass_samples(g)
    geom = swept([samples], _pass_pose(g, g.t_end), form.half_width_m)
    if area is not None and not area.covers(geom):
        raise UserError(f"pass {g.index} at {g.window.requested_heading_deg:g}° does not fit in the "
                        f"operating area: its run-in, measurement and run-out "
                        f"({form.half_width_m * 2:.0f} m wide formation) leave the polygon",
                        path=spec.source or None, key="area.polygon")
    for k, zone in enumerate(keep_out):
        if zone.intersects(geom):
            raise UserError(f"pass {g.index} at {g.window.requested_heading_deg:g}° crosses keep-out "
                            f"zone {k + 1}", path=spec.source or None, key=f"area.keep_out[{k}]")


def _via_poses(a: Pose, b: Pose, obstacles, clearance: float, limit: int = 24) -> list[Pose]:
    """Candidate turning points around the obstacles, nearest the straight a-b line first."""
    from shapely.geometry import LineString, Point
    pts = []
    for ob in obstacles:
        ring = ob.buffer(clearance, quad_segs=2).exterior.simplify(clearance * 0.2)
        pts += list(ring.coords)[:-1]
    line = LineString([(a.n, a.e), (b.n, b.e)])
    pts.sort(key=lambda p: Point(p).distance(line) + 0.1 * Point(p).distance(Point(a.n, a.e)))
    out = []
    for n, e in pts[:limit]:
        d1 = np.array([n - a.n, e - a.e])
        d2 = np.array([b.n - n, b.e - e])
        d = d1 / max(np.linalg.norm(d1), 1e-9) + d2 / max(np.linalg.norm(d2), 1e-9)
        out.append(Pose(float(n), float(e), float(math.atan2(d[1], d[0]))))
    return out


def _corridor(p: Pose, point_ne, w: float):
    """Where the vehicles fly between a point (launch, recovery) and the formation at pose p."""
    from shapely.geometry import LineString
    return LineString([(float(point_ne[0]), float(point_ne[1])), (p.n, p.e)]).buffer(w + 2.0, quad_segs=4)


def _candidates(a: Pose, b: Pose, rho: float, obstacles, clearance: float):
    """Centre paths a -> b: each Dubins word; then the same with a longer straight approach
    into b (path lengths between a Dubins path and one more loiter lap, for when whole laps
    and the speed range leave a gap in the times that can be flown); then detours by one
    turning point around the keep-out zones (and the corners of the area)."""
    yield from dubins(a, b, rho)
    step = max(5.0, 0.2 * rho)
    for d in np.arange(step, 2 * math.pi * rho + step, step):
        before = b.ahead(-float(d))
        for segs in dubins(a, before, rho)[:2]:
            yield segs + [Segment("S", float(d))]
    detours = []
    for v in _via_poses(a, b, obstacles, clearance):
        first, second = dubins(a, v, rho), dubins(v, b, rho)
        if first and second:
            detours.append(first[0] + second[0])
    detours.sort(key=lambda segs: sum(x.length for x in segs))
    yield from detours


def _obstacles(area, keep_out):
    obs = list(keep_out)
    if area is not None:
        # the area's outside, as a ring of thin polygons: its corners become turning points
        obs.append(area.exterior.buffer(0.5))
    return obs


def _transit(a: Pose, b: Pose, T: float, form: Formation, spec: SurveySpec, area, keep_out,
             *, leg: str, loiter_ok: bool = True, why: dict | None = None) -> tuple[list[Segment], float] | None:
    """Rigid formation from pose a to pose b in exactly T s: (segments with speeds, laps) or None.

    `why` (if given) counts what stopped the candidates: 'area' or 'keep_out[k]'."""
    v_min, cruise, v_max = spec.fleet.speed_mps
    rho = form.turn_radius_m
    lap = 2 * math.pi * rho
    clearance = form.half_width_m + rho + 5.0
    for segs in _candidates(a, b, rho, _obstacles(area, keep_out) if (area is not None or keep_out) else [],
                            clearance):
        fit = fit_time(segs, lap if loiter_ok else 0.0, T, cruise, (v_min * 1.01, v_max * 0.99),
                       form.arc_speed_range)
        if fit is None:
            continue
        laps, vs, va = fit
        base = relabel(segs, leg)
        for side in ("R", "L"):
            loops = [circle(rho, side, "loiter")] * laps
            plan_segs = with_speeds(base + loops, vs, va)
            smp, end, _ = sample(a, 0.0, plan_segs, form.half_width_m)
            geom = swept([smp], end, form.half_width_m)
            if clear_of(geom, area, keep_out):
                return plan_segs, laps
            if why is not None:
                if area is not None and not area.covers(geom):
                    why["area.polygon"] = why.get("area.polygon", 0) + 1
                for k, zone in enumerate(keep_out):
                    if zone.intersects(geom):
                        why[f"area.keep_out[{k}]"] = why.get(f"area.keep_out[{k}]", 0) + 1
            if laps == 0:
                break
    return None


def _shortest_clear(a: Pose, b: Pose, form: Formation, area, keep_out, limit: int = 200):
    """The shortest candidate centre path a -> b whose footprint is clear (no loiter), or None."""
    w = form.half_width_m
    obstacles = _obstacles(area, keep_out) if (area is not None or keep_out) else []
    for k, segs in enumerate(_candidates(a, b, form.turn_radius_m, obstacles, w + form.turn_radius_m + 5.0)):
        if k >= limit:
            break
        smp, end, _ = sample(a, 0.0, with_speeds(segs, 1.0, 1.0), w)
        if clear_of(swept([smp], end, w), area, keep_out):
            return segs
    return None


def _min_transit_s(a: Pose, b: Pose, form: Formation, spec: SurveySpec) -> float:
    v_max = spec.fleet.speed_mps[2] * 0.99
    best = math.inf
    for segs in dubins(a, b, form.turn_radius_m)[:1]:
        ls = sum(s.length for s in segs if s.kind == "S")
        la = sum(s.length for s in segs if s.kind != "S")
        best = ls / v_max + la / form.arc_speed_range[1]
    return best


def _individual(a: Pose, b: Pose, r: float, duration: float, leg: str):
    """One vehicle's own Dubins path a -> b at the constant speed that takes `duration` s."""
    segs = dubins(a, b, r)[0]
    L = sum(s.length for s in segs)
    v = L / duration
    return with_speeds(relabel(segs, leg), v, v), L


def _interleave(n: int) -> list[int]:
    """Launch order by slot: neighbours in the formation leave far apart in time."""
    h = (n + 1) // 2
    order = []
    for i in range(h):
        order.append(i)
        if i + h < n:
            order.append(i + h)
    return order


def _stagger(lengths: np.ndarray, order: list[int], gap_s: float, v_lo: float, v_hi: float,
             cruise: float, sign: float) -> np.ndarray | None:
    """Durations tau_k = T0 + sign * rank_k * gap so every vehicle flies within [v_lo, v_hi]."""
    rank = np.empty(len(order))
    rank[np.array(order)] = np.arange(len(order))
    off = sign * rank * gap_s
    lower = np.max(lengths / v_hi - off)
    upper = np.min(lengths / v_lo - off)
    if lower > upper:
        return None
    target = float(np.mean(lengths / cruise - off))
    T0 = float(np.clip(target, lower, upper))
    return T0 + off


def _build(track_local: LocalTrack, spec: SurveySpec, geos: list[PassGeometry], form: Formation,
           origin: Origin, launch_ne: np.ndarray, area, keep_out, gap_s: float, ship_len_m: float):
    f = spec.fleet
    v_min, cruise, v_max = f.speed_mps
    v_lo, v_hi = v_min * 1.03, v_max * 0.97
    n_v = len(form.names)
    q = np.array(form.q_m)
    w = form.half_width_m
    rho = form.turn_radius_m
    src = spec.source or None
    order = _interleave(n_v)
    order = list(np.argsort(q)[order])     # slots port to starboard, interleaved
    # assembly distance: long enough for the launch stagger to fit in the speed range
    spread = (n_v - 1) * gap_s
    # and for the dive to reach survey depth before the formation forms (calibration is at depth)
    L_asm = max(4 * f.turn_radius_m + 2 * w, 1.3 * spread / (1 / v_lo - 1 / v_hi) + 2 * w, 40.0,
                spec.survey.depth_m / DIVE_SLOPE + 10.0)

    # -------- assembly point A, calibration, transit to pass 0
    s0 = _pass_pose(geos[0], geos[0].t_run_in)
    base_theta = math.atan2(s0.e - launch_ne[1], s0.n - launch_ne[0])
    launch_pose_theta = None
    segs_cal: list[Segment] = []
    seg_a = None
    t_a = None
    lap_s = 2 * math.pi * rho / float(np.clip(cruise, *form.arc_speed_range))
    tried = []
    for dth in (0, 30, -30, 60, -60, 90, -90, 135, -135, 180):
        th = base_theta + math.radians(dth)
        A = Pose(launch_ne[0], launch_ne[1], th).ahead(L_asm)
        if not clear_of(_corridor(A, launch_ne, w), area, keep_out):
            tried.append("assembly blocked")
            continue
        sides = ("R", "L") if spec.survey.calibration else ("",)
        for side in sides:
            cal = [circle(rho, side, "calibrate")] if side else []
            cal = with_speeds(cal, cruise, float(np.clip(cruise, *form.arc_speed_range)))
            if cal:
                smp, _, _ = sample(A, 0.0, cal, w)
                if not clear_of(swept([smp], A, w), area, keep_out):
                    tried.append("calibration circle outside the area")
                    continue
            # latest calibration that still reaches pass 0 at cruise; earlier if the ship is near
            t_cal_s = lap_s if cal else 0.0
            t_min = _min_transit_s(A, s0, form, spec)
            segs0 = _shortest_clear(A, s0, form, area, keep_out) or dubins(A, s0, rho)[0]
            nominal = sum(s.length for s in segs0 if s.kind == "S") / cruise + \
                sum(s.length for s in segs0 if s.kind != "S") / float(np.clip(cruise, *form.arc_speed_range))
            t_start_latest = geos[0].t_run_in - max(nominal, t_min) - t_cal_s
            for shift in np.arange(0.0, CAL_MAX_SHIFT_S + 1, CAL_STEP_S):
                t_cal0 = t_start_latest - shift
                if cal:
                    smp, _, _ = sample(A, t_cal0, cal, w)
                    sn, se, _ = track_local.at(smp.t)
                    clearance = float(np.min(np.hypot(sn - smp.n, se - smp.e)))
                    if clearance < max(100.0, 2.0 * ship_len_m):
                        continue
                tr = _transit(A, s0, geos[0].t_run_in - t_cal0 - t_cal_s, form, spec, area, keep_out,
                              leg="transit")
                if tr is None:
                    continue
                segs_cal, seg_a, t_a, launch_pose_theta = cal, tr[0], t_cal0, th
                break
            else:
                tried.append("no time for the calibration clear of the ship" if cal else "no transit")
                continue
            break
        if seg_a is not None:
            break
    if seg_a is None:
        raise UserError("no feasible way from the launch point to the first pass "
                        f"({'; '.join(sorted(set(tried))) or 'blocked'}); move [fleet] launch",
                        path=src, key="fleet.launch")
    A = Pose(launch_ne[0], launch_ne[1], launch_pose_theta).ahead(L_asm)

    # -------- the rigid timeline
    rigid: list[Samples] = []
    pose, now = A, t_a
    if segs_cal:
        smp, pose, now = sample(pose, now, segs_cal, w)
        rigid.append(smp)
    smp, pose, now = sample(pose, now, seg_a, w)
    rigid.append(smp)
    for k, g in enumerate(geos):
        rigid.append(_pass_samples(g))
        pose, now = _pass_pose(g, g.t_end), g.t_end
        if k + 1 < len(geos):
            nxt = geos[k + 1]
            T = nxt.t_run_in - g.t_end
            b = _pass_pose(nxt, nxt.t_run_in)
            why: dict = {}
            tr = _transit(pose, b, T, form, spec, area, keep_out, leg="transit", why=why)
            if tr is None:
                need = _min_transit_s(pose, b, form, spec)
                if need > T:
                    raise _ShortGap(k + 1, need - T, UserError(
                        f"pass {nxt.index} at {nxt.window.requested_heading_deg:g}° starts {T:.0f} s after "
                        f"pass {g.index} ends; the formation needs {need:.0f} s to get there "
                        f"(turns of {rho:.0f} m radius at up to {v_max} m/s)", path=src,
                        key="fleet.speed_mps"))
                key = max(why, key=why.get) if why else "area.polygon"
                what = ("leaves the operating area" if key == "area.polygon" else
                        f"crosses keep-out zone {int(key[len('area.keep_out['):-1]) + 1}")
                raise UserError(f"every transit from pass {g.index} to pass {nxt.index} that the formation "
                                f"can fly in the {T:.0f} s between them {what} (the "
                                f"{2 * w:.0f} m wide formation turns on a {rho:.0f} m radius to keep "
                                f"its inner and outer vehicles within the speed range)", path=src, key=key)
            smp, pose, now = sample(pose, now, tr[0], w)
            rigid.append(smp)

    # -------- dispersal point D and recovery
    P_R = launch_ne
    th_base = math.atan2(P_R[1] - pose.e, P_R[0] - pose.n)
    rec = None
    obstacles = _obstacles(area, keep_out) if (area is not None or keep_out) else []
    for dth in (0, 30, -30, 60, -60, 90, -90, 135, -135, 180):
        th_d = th_base + math.radians(dth)
        D = Pose(P_R[0] - L_asm * math.cos(th_d), P_R[1] - L_asm * math.sin(th_d), th_d)
        if not clear_of(_corridor(D, P_R, w), area, keep_out):
            continue
        for segs in _candidates(pose, D, rho, obstacles, w + rho + 5.0):
            segs_v = with_speeds(relabel(segs, "recover"), cruise, float(np.clip(cruise, *form.arc_speed_range)))
            smp, end, t_d = sample(pose, now, segs_v, w)
            if clear_of(swept([smp], end, w), area, keep_out):
                rec = (smp, end, t_d)
                break
        if rec is not None:
            break
    if rec is None:
        raise UserError("no feasible way from the last pass back to the recovery point inside the "
                        "operating area", path=src, key="fleet.launch")
    rigid.append(rec[0])
    D, t_d = rec[1], rec[2]

    # -------- per-vehicle assembly and dispersal
    starts = [Pose(launch_ne[0], launch_ne[1], launch_pose_theta)] * n_v
    slots_a = [Pose(*A.side(qi), A.theta) for qi in q]
    slots_d = [Pose(*D.side(qi), D.theta) for qi in q]
    end_pose = Pose(P_R[0], P_R[1], D.theta)
    len_a = np.array([sum(s.length for s in dubins(starts[i], slots_a[i], f.turn_radius_m)[0]) for i in range(n_v)])
    len_d = np.array([sum(s.length for s in dubins(slots_d[i], end_pose, f.turn_radius_m)[0]) for i in range(n_v)])
    dur_a = _stagger(len_a, order, gap_s, v_lo, v_hi, cruise, -1.0)
    dur_d = _stagger(len_d, order, gap_s, v_lo, v_hi, cruise, +1.0)
    if dur_a is None or dur_d is None:
        raise UserError("cannot stagger the launch within the speed range", path=src, key="fleet.speed_mps")

    depth = spec.survey.depth_m
    rig = _concat(rigid)
    vehicles = []
    for i, name in enumerate(form.names):
        pts = []  # (t, n, e, depth, leg, pass, lane)
        segs, _ = _individual(starts[i], slots_a[i], f.turn_radius_m, dur_a[i], "transit")
        smp, _, _ = sample(starts[i], t_a - dur_a[i], segs)
        pts += _points(smp, smp.n, smp.e, None)
        n_i, e_i = rig.offset(q[i])
        pts += _points(rig, n_i, e_i, form.lane[i])
        segs, _ = _individual(slots_d[i], end_pose, f.turn_radius_m, dur_d[i], "recover")
        smp, end, t_fin = sample(slots_d[i], t_d, segs)
        pts += _points(smp, smp.n, smp.e, None)
        pts.append((t_fin, end.n, end.e, 0.0, "recover", None, None))
        vehicles.append((name, _with_depth(pts, depth)))
    return vehicles, {"assembly_m": L_asm, "launch_interval_s": gap_s, "formation_turn_radius_m": rho,
                      "launch_heading_deg": math.degrees(launch_pose_theta) % 360.0,
                      "calibration_start_t": t_a if segs_cal else None}


class _ShortGap(Exception):
    def __init__(self, index: int, short_s: float, error: UserError):
        super().__init__(str(error))
        self.index, self.short_s, self.error = index, short_s, error


def _concat(parts: list[Samples]) -> Samples:
    return Samples(np.concatenate([p.t for p in parts]), np.concatenate([p.n for p in parts]),
                   np.concatenate([p.e for p in parts]), np.concatenate([p.theta for p in parts]),
                   [x for p in parts for x in p.leg], [x for p in parts for x in p.pass_index])


def _points(smp: Samples, n: np.ndarray, e: np.ndarray, lane: int | None):
    return [(float(smp.t[j]), float(n[j]), float(e[j]), None, smp.leg[j], smp.pass_index[j],
             lane if smp.pass_index[j] is not None and smp.leg[j] in ("run_in", "measure", "run_out")
             else None)
            for j in range(len(smp.t))]


def _with_depth(pts: list, depth: float) -> list:
    """Dive from the surface at launch and climb to it at recovery on a gentle glide, inserting
    a waypoint where the glide meets the survey depth so legs stay straight at constant speed."""
    t = np.array([p[0] for p in pts])
    n = np.array([p[1] for p in pts])
    e = np.array([p[2] for p in pts])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])
    L_glide = depth / DIVE_SLOPE
    out = list(pts)
    # insert the points where the glide ends / begins
    for s_mark in (L_glide, s[-1] - L_glide):
        if 0 < s_mark < s[-1]:
            j = int(np.searchsorted(s, s_mark))
            if abs(s[j] - s_mark) < 0.5 or abs(s[j - 1] - s_mark) < 0.5:
                continue
            f = (s_mark - s[j - 1]) / (s[j] - s[j - 1])
            prev = out[j - 1]
            ins = (t[j - 1] + f * (t[j] - t[j - 1]), n[j - 1] + f * (n[j] - n[j - 1]),
                   e[j - 1] + f * (e[j] - e[j - 1]), None, prev[4], prev[5], prev[6])
            out.insert(j, ins)
            t, n, e = np.insert(t, j, ins[0]), np.insert(n, j, ins[1]), np.insert(e, j, ins[2])
            s = np.insert(s, j, s_mark)
    d = np.minimum(depth, np.minimum(s, s[-1] - s) * DIVE_SLOPE)
    d = np.clip(d, 0.0, depth)
    return [(p[0], p[1], p[2], float(d[k]), p[4], p[5], p[6]) for k, p in enumerate(out)]


def _waypoints(pts: list, origin: Origin) -> tuple[Waypoint, ...]:
    # drop zero-length duplicates, keeping the later label (the leg that starts there)
    clean = []
    for p in pts:
        if clean and abs(p[0] - clean[-1][0]) < 1e-6:
            clean[-1] = p
        else:
            clean.append(p)
    t = np.array([p[0] for p in clean])
    n = np.array([p[1] for p in clean])
    e = np.array([p[2] for p in clean])
    d = np.array([p[3] for p in clean])
    lat, lon = ned_to_geodetic(n, e, origin)
    dist = np.sqrt(np.diff(n) ** 2 + np.diff(e) ** 2 + np.diff(d) ** 2)
    speed = np.concatenate([dist / np.diff(t), [0.0]])
    return tuple(Waypoint(t=float(t[k]), north=float(n[k]), east=float(e[k]), depth=float(d[k]),
                          lat=float(lat[k]), lon=float(lon[k]), speed=float(speed[k]), leg=p[4],
                          pass_index=p[5], lane=p[6]) for k, p in enumerate(clean))


def _energy_j(v: VehiclePlan, spec: SurveySpec) -> float:
    """P = hotel + k v^3 over each leg (the spec's energy model)."""
    a = v.arrays()
    dt = np.diff(a["t"])
    sp = a["speed"][:-1]
    return float(np.sum((spec.fleet.hotel_power_w + spec.fleet.drag_k * sp ** 3) * dt))


def _jsonable(obj):
    if dataclasses.is_dataclass(obj):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(obj).items()}
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def summarise(plan: Plan, spec: SurveySpec) -> dict:
    per = {}
    for v in plan.vehicles:
        a = v.arrays()
        dist = float(np.sum(np.sqrt(np.diff(a["north"]) ** 2 + np.diff(a["east"]) ** 2 + np.diff(a["depth"]) ** 2)))
        e = _energy_j(v, spec)
        per[v.name] = {"distance_m": dist, "time_s": float(a["t"][-1] - a["t"][0]),
                       "energy_j": e, "energy_wh": e / 3600.0,
                       "t_launch": float(a["t"][0]), "t_recovered": float(a["t"][-1])}
    t0 = min(p["t_launch"] for p in per.values())
    t1 = max(p["t_recovered"] for p in per.values())
    return {"duration_s": t1 - t0, "t_start": t0, "t_end": t1, "vehicles": per,
            "passes": len(plan.passes), "grid_points": len(plan.grid)}


def make_plan(track: ShipTrack, spec: SurveySpec, *, optimise: bool = True) -> Plan:
    """Plan the survey; `optimise` hands the closed-form plan to fleetplan.timing when present."""
    src = spec.source or None
    s, f = spec.survey, spec.fleet
    if len(track) < 2:
        raise UserError("the ship track has fewer than two fixes", path=track.source or None)
    if not s.headings_deg:
        raise UserError("no headings requested", path=src, key="survey.headings_deg")
    origin = _origin(spec, track)
    local = track.to_local(origin)
    area, keep_out = _polygons(spec, origin)
    form = assign_lanes(spec)
    centre_ne = (0.0, 0.0) if s.centre is not None else None
    miss_max = spec.ship.length_m + s.lanes * s.lane_spacing_m

    def need(U):
        return need_s(spec, U, path=src)

    gap = max(s.min_pass_separation_s, 0.0)
    for _attempt in range(4):
        windows = find_passes(local, s.headings_deg, s.heading_tolerance_deg, need, centre_ne=centre_ne,
                              centre_max_miss_m=miss_max, min_gap_s=gap, path=track.source or None)
        geos = [plan_pass(i, w, local, spec, form, path=src) for i, w in enumerate(windows)]
        for g in geos:
            _check_pass_area(g, form, area, keep_out, spec)
        if f.launch is not None:
            ln, le, _ = geodetic_to_ned(f.launch.lat, f.launch.lon, origin)
            launch_ne = np.array([float(ln), float(le)])
        else:
            # a point behind the first pass's run-in, on its line, as far as a long assembly
            g0 = geos[0]
            back = g0.centre_at(g0.t_run_in) - 200.0 * np.array([math.cos(g0.heading_rad), math.sin(g0.heading_rad)])
            launch_ne = back
        if area is not None:
            from shapely.geometry import Point
            if not area.covers(Point(*launch_ne)):
                raise UserError("the launch point is outside the operating area", path=src, key="fleet.launch")
        gap_s = max(3.0, 1.5 * f.min_separation_m / (f.speed_mps[0] * 1.03))
        try:
            vehicles, info = None, None
            for _try in range(3):
                vehicles, info = _build(local, spec, geos, form, origin, launch_ne, area, keep_out,
                                        gap_s, spec.ship.length_m)
                plan = _assemble(track, local, spec, origin, geos, form, vehicles, info)
                sep = checks.check_separation(plan, spec)
                if not sep:
                    break
                gap_s *= 1.6
            break
        except _ShortGap as short:
            gap = max(gap, 0.0) + short.short_s + 30.0
            last = short.error
    else:
        raise last
    problems = checks.validate(plan, spec, None, area=area, keep_out=keep_out, separation=False) + sep
    checks.refuse(problems, spec)
    plan.summary["timing"] = "closed-form"
    notes = []
    lat, lon = ned_to_geodetic(launch_ne[0], launch_ne[1], origin)
    plan.extra["formation"]["launch"] = {"lat": float(lat), "lon": float(lon), "north": float(launch_ne[0]),
                                         "east": float(launch_ne[1]), "given": f.launch is not None}
    if f.launch is None:
        notes.append(f"[fleet] launch not given: launching and recovering at {float(lat):.6f}, "
                     f"{float(lon):.6f}, 200 m behind pass 0's run-in")
    if run_in_m(spec) > s.run_in_m:
        notes.append(f"run-in lengthened from {s.run_in_m:g} m to {run_in_m(spec):g} m (two turn radii) "
                     f"so vehicles settle on their lanes")
    plan.summary["notes"] = notes
    if optimise:
        try:
            from fleetplan import timing
            optimiser = timing.optimise
        except (ImportError, AttributeError) as exc:
            plan.summary["timing"] = f"closed-form (optimiser unavailable: {exc})"
        else:
            try:
                better = optimiser(plan, spec, track)
            except Exception as exc:  # the closed-form plan is valid: keep it, say why
                plan.summary["timing"] = f"closed-form (optimiser failed: {exc})"
                return plan
            problems = checks.validate(better, spec, None, area=area, keep_out=keep_out)
            if problems:
                plan.summary["timing"] = f"closed-form (optimised plan rejected: {problems[0]})"
            else:
                plan = better
                plan.summary.update({k: v for k, v in summarise(plan, spec).items()})
                plan.summary.setdefault("timing", "optimised")
                if not str(plan.summary["timing"]).startswith("optimised"):
                    plan.summary["timing"] = "optimised"
    return plan


def _assemble(track: ShipTrack, local: LocalTrack, spec: SurveySpec, origin: Origin,
              geos: list[PassGeometry], form: Formation, vehicles, info) -> Plan:
    s = spec.survey
    wps = {name: _waypoints(pts, origin) for name, pts in vehicles}
    t_first = min(w[0].t for w in wps.values())
    shift = min(0.0, math.floor(t_first))     # times stay >= 0: the plan's epoch moves back if needed
    def sh(t):
        return t - shift
    vplans = tuple(VehiclePlan(name, tuple(dataclasses.replace(w, t=sh(w.t)) for w in wps[name]))
                   for name, _ in vehicles)
    lane_vehicle = {form.lane[i]: form.names[i] for i in range(len(form.names))}
    grid = []
    passes = []
    for g in geos:
        for li, x, y, t in zip(g.grid_lane, g.grid_x, g.grid_y, g.grid_t):
            grid.append(GridPoint(g.index, int(li), lane_vehicle[int(li)], float(x), float(y),
                                  s.depth_m, sh(float(t))))
        gate = g.centre_at(g.t_gate)
        glat, glon = ned_to_geodetic(gate[0], gate[1], origin)
        w = g.window
        passes.append(Pass(g.index, float(w.requested_heading_deg), sh(g.t_gate), s.direction, {
            "ship_heading_deg": g.ship_heading_deg, "ship_speed_mps": g.ship_speed_mps,
            "vehicle_speed_mps": g.speed_mps,
            "vehicle_heading_deg": math.degrees(g.heading_rad) % 360.0,
            "gate": {"north": float(gate[0]), "east": float(gate[1]), "lat": float(glat), "lon": float(glon)},
            "t_run_in": sh(g.t_run_in), "t_measure": sh(g.t_measure), "t_run_out": sh(g.t_run_out),
            "t_end": sh(g.t_end), "leg": {"t0": sh(w.leg.t0), "t1": sh(w.leg.t1),
                                          "heading_deg": w.leg.heading_deg},
            "centre_miss_m": w.centre_miss_m, "lane_error_m": float(np.max(g.lane_error_m)),
            "run_in_m": run_in_m(spec), "run_out_m": s.run_out_m}))
    ship_track = LocalTrack(t=local.t - shift, north=local.north, east=local.east,
                            heading_deg=local.heading_deg, speed_mps=local.speed_mps)
    ship = {"length_m": spec.ship.length_m, "beam_m": spec.ship.beam_m, "draft_m": spec.ship.draft_m,
            "transponders": [dataclasses.asdict(tp) for tp in spec.ship.transponders]}
    extra = {}
    rng = getattr(spec, "range", None)
    if rng is not None and rng.transponders:
        tps = []
        for tp in rng.transponders:
            n, e, _ = geodetic_to_ned(tp.lat, tp.lon, origin)
            tps.append({**dataclasses.asdict(tp), "north": float(n), "east": float(e)})
        extra["range"] = {"transponders": tps}
    info = dict(info)
    if info.get("calibration_start_t") is not None:
        info["calibration_start_t"] = sh(info["calibration_start_t"])
    extra["formation"] = {"vehicles": [{"name": form.names[i], "lane": form.lane[i], "y_m": form.y_m[i],
                                        "slot_m": form.q_m[i]} for i in range(len(form.names))],
                          **info}
    extra["track_source"] = {"file": track.source, "heading_source": track.heading_source,
                             "report": list(track.report)}
    plan = Plan(epoch=track.epoch + timedelta(seconds=shift), origin=origin, ship_track=ship_track,
                passes=tuple(passes), vehicles=vplans, grid=tuple(grid), summary={},
                ship=ship, survey=_jsonable(spec), extra=extra)
    plan.summary.update(summarise(plan, spec))
    return plan
