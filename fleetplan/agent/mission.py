"""Each vehicle's mission, generated from the plan as MOOS-style `.bhv` text for the helm.

The plan's timed waypoints are grouped into legs (consecutive waypoints of one kind, pass and
lane, split where the planned speed or depth changes) and each leg becomes one behaviour, the
legs chained by flags (`LEG = k` -> its endflag posts `LEG = k+1`; the last posts
`MISSION = complete`):

- transit, loiter, recover: BHV_Waypoint through the planned points at the planned speed, with
  a BHV_ConstantDepth at the leg's final depth; a loiter ends at its planned time at the latest
  (`LegStaging` with `loiter_deadlines`). A formation loiter stays a waypoint orbit: the
  plan's loiter circles of neighbouring vehicles are the same circle shifted by the lane
  spacing, flown in step, so an orbit of each vehicle's own (BHV_Rendezvous's) would cross its
  neighbours'. A loiter that ends a vehicle's approach alone (a single vehicle, or one without
  a formation) is flown as BHV_Rendezvous on the next leg's start at its planned time.
- calibrate: BHV_CalibrationCircle (centre, radius and sense fitted to the planned circle).
- run_in + measure + run_out of one pass: one BHV_LaneRun relative to the ship's *reported*
  track (SHIP_X/Y/HEADING/SPEED/TIME), its lane offset and gate taken from the plan's geometry in
  the planned ship frame at the pass's gate time, `gate_time` = the planned time the vehicle
  passes that gate, so the vehicle adjusts its speed on the run-in to be there on time.
- throughout: BHV_OpRegion from the plan's area (and a depth and time limit) and
  BHV_AvoidCollision against the other vehicles' reports, off while on a lane (IN_LANE).

Frames: the helm's x is east and y north, metres about the plan origin (NAV_X = east).
The text parses with `behaviors.bhv.parse_bhv` and runs in `behaviors.Helm`; the agent posts
`DEPLOY = true` to start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleetplan.geodesy import geodetic_to_ned
from fleetplan.plan import Plan, VehiclePlan, Waypoint

MEASURE_LEGS = ("run_in", "measure", "run_out")


@dataclass(frozen=True)
class MissionOptions:
    lead_m: float = 6.0                 # Fig. 3's d_lookahead on waypoint legs
    lane_lead_m: float = 6.0            # and on the lane (short: a current gives L * c / v off track)
    capture_radius_m: float = 2.0
    slip_radius_m: float = 4.0
    speed_min_mps: float | None = None  # LaneRun's speed range (default: the plan's fleet speeds)
    speed_max_mps: float | None = None
    depth_margin_m: float = 5.0         # OpRegion max depth: deepest planned + this
    time_margin_s: float = 900.0        # OpRegion max time: mission end + this
    region_margin_m: float = 50.0       # polygon used when the plan has no area: waypoints' box + this
    avoid: bool = True
    avoid_min_cpa_m: float | None = None   # default: the plan's min separation / 2
    avoid_max_cpa_m: float | None = None   # default: the plan's min separation
    split_speed_mps: float = 0.02
    split_depth_m: float = 0.5


@dataclass(frozen=True)
class Leg:
    index: int                 # 1-based, as LEG = index
    kind: str                  # transit, calibrate, lane, loiter, recover
    waypoints: tuple[Waypoint, ...]   # the leg's points, its end point included
    pass_index: int | None = None
    lane: int | None = None

    @property
    def t_start(self) -> float:
        return self.waypoints[0].t

    @property
    def t_end(self) -> float:
        return self.waypoints[-1].t


def legs_of(vp: VehiclePlan, opts: MissionOptions = MissionOptions()) -> list[Leg]:
    """The vehicle's legs in order (see the module doc)."""
    wps = vp.waypoints
    if len(wps) < 2:
        return []
    groups: list[list[int]] = []
    for i in range(len(wps) - 1):
        w = wps[i]
        kind = "lane" if w.leg in MEASURE_LEGS else w.leg
        key = (kind, w.pass_index if kind == "lane" else None, w.lane if kind == "lane" else None)
        if groups:
            j0 = groups[-1][0]
            w0 = wps[j0]
            k0 = "lane" if w0.leg in MEASURE_LEGS else w0.leg
            key0 = (k0, w0.pass_index if k0 == "lane" else None, w0.lane if k0 == "lane" else None)
            same = key == key0
            if same and kind not in ("lane", "calibrate"):
                prev = wps[i - 1]
                same = (abs(w.speed - prev.speed) <= opts.split_speed_mps
                        and abs(wps[i + 1].depth - w.depth) <= opts.split_depth_m
                        and abs(w.depth - prev.depth) <= opts.split_depth_m)
            if same:
                groups[-1].append(i)
                continue
        groups.append([i])
    legs = []
    for k, g in enumerate(groups):
        pts = tuple(wps[g[0]: g[-1] + 2])
        w0 = wps[g[0]]
        kind = "lane" if w0.leg in MEASURE_LEGS else w0.leg
        legs.append(Leg(k + 1, kind, pts, w0.pass_index if kind == "lane" else None,
                        w0.lane if kind == "lane" else None))
    return legs


def _fmt(v: float) -> str:
    return f"{v:.2f}".rstrip("0").rstrip(".") if abs(v) < 1e7 else f"{v:.6g}"


def _pts(points) -> str:
    return ":".join(f"{_fmt(x)},{_fmt(y)}" for x, y in points)


def _xy(w: Waypoint) -> tuple[float, float]:
    return (w.east, w.north)


def _heading_at(track, t: float) -> float:
    h = np.unwrap(np.radians(track.heading_deg))
    return float(np.degrees(np.interp(t, track.t, h)) % 360.0)


def lane_geometry(plan: Plan, leg: Leg) -> dict:
    """LaneRun parameters of a pass leg from the plan, in the planned ship frame at the gate time."""
    tr = plan.ship_track
    pas = next((p for p in plan.passes if p.index == leg.pass_index), None)
    wps = leg.waypoints
    start, end = wps[0], wps[-1]
    if pas is not None:
        t_gate = pas.t_gate
    else:
        ms = [w for w in wps if w.leg == "measure"]
        t_gate = ms[0].t if ms else start.t
    # the vehicle's planned position at the gate time (straight legs at constant speed)
    ts = np.array([w.t for w in wps])
    vn = float(np.interp(t_gate, ts, [w.north for w in wps]))
    ve = float(np.interp(t_gate, ts, [w.east for w in wps]))
    sn, se = (float(v) for v in tr.at(t_gate)[:2])
    sh = math.radians(_heading_at(tr, t_gate))
    dn, de = vn - sn, ve - se
    along = dn * math.cos(sh) + de * math.sin(sh)           # ship frame x (to the bow)
    offset = -dn * math.sin(sh) + de * math.cos(sh)        # ship frame y (to starboard)
    dx, dy = end.east - start.east, end.north - start.north
    length = math.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    lane_hdg = math.degrees(math.atan2(ux, uy)) % 360.0
    s0 = (start.east - ve) * ux + (start.north - vn) * uy
    s1 = (end.east - ve) * ux + (end.north - vn) * uy
    return {"lane_offset": offset, "gate_along": along, "heading": lane_hdg, "span": (s0, s1),
            "gate_time": t_gate, "speed": start.speed, "depth": max(w.depth for w in wps)}


def circle_fit(points) -> tuple[tuple[float, float], float, bool]:
    """(centre (x, y), radius, clockwise) of a planned circle's points (x east, y north)."""
    p = np.asarray(points, float)
    if len(p) > 2 and np.allclose(p[0], p[-1]):
        p = p[:-1]
    # algebraic (Kasa) fit: x^2 + y^2 = 2 a x + 2 b y + c
    A = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(A, (p ** 2).sum(1), rcond=None)
    a, b, c = sol
    r = math.sqrt(max(c + a * a + b * b, 0.0))
    x, y = p[:, 0] - a, p[:, 1] - b
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return (float(a), float(b)), r, area < 0     # negative area in (east, north): clockwise on a map


def _region(plan: Plan, vp: VehiclePlan, opts: MissionOptions) -> list[tuple[float, float]]:
    area = (plan.survey.get("area") or {}) if isinstance(plan.survey, dict) else {}
    poly = area.get("polygon") if isinstance(area, dict) else None
    pts = []
    if poly:
        for p in poly:
            lat, lon = (p["lat"], p["lon"]) if isinstance(p, dict) else (p[0], p[1])
            n, e, _ = geodetic_to_ned(float(lat), float(lon), plan.origin)
            pts.append((float(e), float(n)))
    inside = pts and all(_in_poly(_xy(w), pts) for w in vp.waypoints)
    if not inside:
        xs = [w.east for w in vp.waypoints]
        ys = [w.north for w in vp.waypoints]
        m = opts.region_margin_m
        pts = [(min(xs) - m, min(ys) - m), (max(xs) + m, min(ys) - m),
               (max(xs) + m, max(ys) + m), (min(xs) - m, max(ys) + m)]
    return pts


def _in_poly(pt, poly) -> bool:
    x, y = pt
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _fleet(plan: Plan) -> dict:
    s = plan.survey.get("fleet", {}) if isinstance(plan.survey, dict) else {}
    return s if isinstance(s, dict) else {}


def mission_bhv(plan: Plan, vehicle: str, opts: MissionOptions = MissionOptions()) -> str:
    """The `.bhv` text of one vehicle's mission (see the module doc)."""
    vp = plan.vehicle(vehicle)
    legs = legs_of(vp, opts)
    fleet = _fleet(plan)
    speeds = fleet.get("speed_mps") or [0.5, 1.5, 2.0]
    v_min = opts.speed_min_mps if opts.speed_min_mps is not None else float(speeds[0])
    v_max = opts.speed_max_mps if opts.speed_max_mps is not None else float(speeds[-1])
    sep = float(fleet.get("min_separation_m", 2.0) or 2.0)
    single = len(plan.vehicles) == 1
    out = [f"// fleetplan mission for {vehicle}: {len(legs)} legs from {len(vp.waypoints)} planned waypoints",
           "// x = east, y = north, metres about the plan origin "
           f"({plan.origin.lat:.7f}, {plan.origin.lon:.7f}); depth m down; speed m/s; times s after the epoch",
           "",
           "initialize DEPLOY = false",
           "initialize LEG = 1",
           "initialize MISSION = pending",
           "initialize IN_LANE = false",
           "initialize IN_FORMATION = false",
           ""]
    for leg in legs:
        last = leg.index == len(legs)
        end = "MISSION = complete" if last else f"LEG = {leg.index + 1}"
        cond = [f"DEPLOY = true", f"LEG = {leg.index}"]
        head = (f"// LEG {leg.index}: {leg.kind}"
                + (f" pass {leg.pass_index} lane {leg.lane}" if leg.kind == "lane" else "")
                + f", t = {leg.t_start:.1f} .. {leg.t_end:.1f} s")
        out.append(head)
        depth = leg.waypoints[-1].depth
        if leg.kind == "lane":
            g = lane_geometry(plan, leg)
            body = [f"lane_offset = {g['lane_offset']:.3f}", f"gate_along = {g['gate_along']:.3f}",
                    f"heading = {g['heading']:.3f}", f"span = {g['span'][0]:.2f}:{g['span'][1]:.2f}",
                    f"gate_time = {g['gate_time']:.2f}", f"speed = {_fmt(g['speed'])}",
                    f"speed_min = {_fmt(v_min)}", f"speed_max = {_fmt(v_max)}",
                    f"depth = {_fmt(g['depth'])}", f"lead = {_fmt(opts.lane_lead_m)}",
                    f"gateflag = LANE_GATE = {leg.pass_index}", "runflag = IN_LANE = true"]
            out += _behavior("BHV_LaneRun", f"leg{leg.index:03d}_lane_p{leg.pass_index}", cond,
                             [end, f"MEASURED_PASS = {leg.pass_index}", "IN_LANE = false"], body)
            continue
        if leg.kind == "calibrate":
            (cx, cy), r, cw = circle_fit([_xy(w) for w in leg.waypoints])
            body = [f"center = {_fmt(cx)},{_fmt(cy)}", f"radius = {_fmt(r)}",
                    f"speed = {_fmt(leg.waypoints[0].speed)}", f"depth = {_fmt(depth)}",
                    "turns = 1", f"clockwise = {'true' if cw else 'false'}",
                    f"lead = {_fmt(min(opts.lead_m, r))}", f"tolerance = {_fmt(max(2.0, 0.25 * r))}",
                    "runflag = IN_FORMATION = true"]
            out += _behavior("BHV_CalibrationCircle", f"leg{leg.index:03d}_calibrate", cond,
                             [end, "IN_FORMATION = false"], body)
            continue
        nxt = legs[leg.index] if not last else None
        if leg.kind == "loiter" and single and nxt is not None:
            p = leg.waypoints[-1]
            (cx, cy), r, cw = circle_fit([_xy(w) for w in leg.waypoints])
            body = [f"point = {_fmt(p.east)},{_fmt(p.north)}", f"arrival_time = {p.t:.2f}",
                    f"speed_min = {_fmt(v_min)}", f"speed_max = {_fmt(v_max)}",
                    f"loiter_radius = {_fmt(max(r, 5.0))}", f"capture_radius = {_fmt(opts.capture_radius_m)}",
                    f"clockwise = {'true' if cw else 'false'}", f"depth = {_fmt(depth)}"]
            out += _behavior("BHV_Rendezvous", f"leg{leg.index:03d}_rendezvous", cond, [end], body)
            out += _behavior("BHV_ConstantDepth", f"leg{leg.index:03d}_depth", cond, [],
                             [f"depth = {_fmt(depth)}", "duration = no-time-limit"])
            continue
        pts = [_xy(w) for w in leg.waypoints]
        body = [f"points = {_pts(pts[1:] if len(pts) > 1 else pts)}",
                f"speed = {_fmt(max(leg.waypoints[0].speed, v_min))}",
                f"capture_radius = {_fmt(opts.capture_radius_m)}", f"slip_radius = {_fmt(opts.slip_radius_m)}",
                "capture_line = true", f"lead = {_fmt(opts.lead_m)}", "lead_damper = 1", "repeat = 0"]
        out += _behavior("BHV_Waypoint", f"leg{leg.index:03d}_{leg.kind}", cond, [end], body)
        out += _behavior("BHV_ConstantDepth", f"leg{leg.index:03d}_depth", cond, [],
                         [f"depth = {_fmt(depth)}", "duration = no-time-limit"])
    # the safety envelope and collision avoidance, for the whole mission
    poly = _region(plan, vp, opts)
    t_end = vp.waypoints[-1].t if vp.waypoints else 0.0
    t0 = vp.waypoints[0].t if vp.waypoints else 0.0
    max_depth = max((w.depth for w in vp.waypoints), default=0.0) + opts.depth_margin_m
    out += _behavior("BHV_OpRegion", "opregion", ["DEPLOY = true"], [],
                     [f"polygon = {_pts(poly)}", f"max_depth = {_fmt(max_depth)}",
                      f"max_time = {_fmt(t_end - t0 + opts.time_margin_s)}",
                      "trigger_entry_time = 1", "trigger_exit_time = 1"], pwt=None)
    if opts.avoid and len(plan.vehicles) > 1:
        lo = opts.avoid_min_cpa_m if opts.avoid_min_cpa_m is not None else 0.5 * sep
        hi = opts.avoid_max_cpa_m if opts.avoid_max_cpa_m is not None else sep
        # not on the lanes nor on the calibration circles: there the formation's geometry keeps
        # the vehicles apart (parallel lanes, concentric circles a lane spacing apart), and
        # avoidance on neighbours' reports, seconds old and extrapolated straight while they
        # turn, would only push a vehicle off its lane or break its circle
        out += _behavior("BHV_AvoidCollision", "avoid", ["DEPLOY = true", "MISSION != complete",
                                                         "IN_LANE = false", "IN_FORMATION = false"], [],
                         [f"min_util_cpa_dist = {_fmt(lo)}", f"max_util_cpa_dist = {_fmt(hi)}",
                          f"pwt_inner_dist = {_fmt(2 * hi)}", f"pwt_outer_dist = {_fmt(4 * hi)}",
                          f"completed_dist = {_fmt(8 * hi)}", "pwt_grade = linear", "time_on_leg = 15"],
                         pwt=300)
    return "\n".join(out) + "\n"


def _behavior(kind: str, name: str, conditions: list[str], endflags: list[str], body: list[str],
              pwt: float | None = 100) -> list[str]:
    lines = ["Behavior = " + kind, "{", f"  name = {name}"]
    if pwt is not None:
        lines.append(f"  pwt = {_fmt(pwt)}")
    lines += [f"  condition = {c}" for c in conditions]
    lines += [f"  endflag = {e}" for e in endflags]
    lines += [f"  {b}" for b in body]
    lines += ["}", ""]
    return lines


def mission_helm(plan: Plan, vehicle: str, opts: MissionOptions = MissionOptions(), *,
                 max_speed_mps: float | None = None, max_depth_m: float | None = None):
    """The vehicle's helm, loaded from its generated `.bhv` text (what a real vehicle would get)."""
    from behaviors import Domain, load_helm, parse_bhv

    text = mission_bhv(plan, vehicle, opts)
    vp = plan.vehicle(vehicle)
    fleet = _fleet(plan)
    speeds = fleet.get("speed_mps") or [0.5, 1.5, 2.0]
    vmax = max_speed_mps or max(3.0, float(speeds[-1]) + 0.5)
    dmax = max_depth_m or max(20.0, 2 * max((w.depth for w in vp.waypoints), default=0.0))
    helm = load_helm(parse_bhv(text, path=f"<{vehicle} mission>"),
                     domain=Domain(max_speed_mps=vmax, max_depth_m=dmax, optional=frozenset()),
                     ownship=vehicle)
    return helm, text


class LegStaging:
    """Keeps only the current and the next legs' behaviours in the helm.

    The helm evaluates every behaviour's conditions on every iteration; a plan of forty legs
    has some ninety behaviours of which four can run at a time (measured: 4.7 ms an iteration
    with all of them, a tenth of that staged). The legs are named `legNNN_...` by
    `mission_bhv` and run in order (LEG only grows), so the later ones wait here and join the
    helm when LEG reaches the leg before them: they are in the helm, idle, on the iteration
    their condition first holds, exactly as if they had been there all along.
    """

    def __init__(self, helm, ahead: int = 1, deadlines: dict[int, float] | None = None) -> None:
        self.helm = helm
        self.ahead = ahead
        self.deadlines = dict(deadlines or {})   # leg -> helm time by which it hands over (see sync)
        self.waiting: dict[int, list] = {}
        self.retired: list = []      # behaviours of legs left behind (see `_retire`)
        keep = []
        for b in helm.behaviors:
            k = _leg_number(b.name)
            if k is None or k <= 1 + ahead:
                keep.append(b)
            else:
                self.waiting.setdefault(k, []).append(b)
        helm.behaviors = keep
        self._leg = 1

    def sync(self) -> None:
        """Call after each helm step: bring in the legs now within reach, and hand a leg with a
        deadline (a loiter: it only fills time) over to the next one when its time is up.

        A loiter flown as planned points takes as long as the vehicle takes to go round, and
        lateness from the legs before it carries on into the pass; the plan's loiter ends at
        a planned time, so at that time the vehicle leaves it for the run-in, wherever it is
        on the orbit (late, it is behind on the orbit, still heading round toward the exit)."""
        leg = int(self.helm.bb.num("LEG", 1.0) or 1)
        due = self.deadlines.get(leg)
        if due is not None and self.helm.bb.time_s >= due:
            del self.deadlines[leg]
            leg += 1
            self.helm.post("LEG", float(leg))
        if leg == self._leg:
            return
        self._leg = leg
        self._retire(leg)
        if not self.waiting:
            return
        for k in sorted(self.waiting):
            if k > leg + self.ahead:
                break
            for b in self.waiting.pop(k):
                self.helm.add(b)


    def _retire(self, leg: int) -> None:
        """Take out the behaviours of legs already left: each runs under `LEG = k` and LEG
        only grows, so one of an earlier leg stays idle for the rest of the mission (a leg's
        ConstantDepth never completes: forty legs on, forty idle behaviours would be checked
        at every iteration). Only quiet ones go (idle, nothing to read or post while idle):
        the helm decides exactly as it would with them."""
        keep = []
        for b in self.helm.behaviors:
            k = _leg_number(b.name)
            if (k is not None and k < leg and b.state == "idle" and b._idle_is_quiet()
                    and any(c.raw.replace(" ", "") == f"LEG={k}" for c in b.conditions)):
                self.retired.append(b)
            else:
                keep.append(b)
        if len(keep) != len(self.helm.behaviors):
            self.helm.behaviors = keep


def _leg_number(name: str) -> int | None:
    if name.startswith("leg") and name[3:6].isdigit():
        return int(name[3:6])
    return None


def loiter_deadlines(plan: Plan, vehicle: str, opts: MissionOptions = MissionOptions()) -> dict[int, float]:
    """Leg number -> planned end time of each formation loiter leg (for `LegStaging`)."""
    if len(plan.vehicles) == 1:
        return {}                      # a lone vehicle's loiter is a BHV_Rendezvous (timed by itself)
    legs = legs_of(plan.vehicle(vehicle), opts)
    return {leg.index: leg.t_end for leg in legs if leg.kind == "loiter" and leg.index < len(legs)}
