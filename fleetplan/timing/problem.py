"""The fleet's timing problem: least energy to fly every gap of the plan on time.

Decision variables (CasADi Opti, solved by IPOPT with `expand=True`): for every transit its
speed on straights and on turns, the departures from launch and the arrivals at recovery
(through those speeds), and for every pass the radius and speed of the loiter circles the
waiting vehicles share. The measurement legs (run_in, measure, run_out) and the calibration
stay where and when the intercept geometry put them.

A transit between passes that the closed-form planner flew as a rigid formation (every
vehicle at a fixed slot about a centre path) is either flown by each vehicle on its own
shortest path (`individual`) or kept rigid: one centre Dubins path with a radius wide enough
that the inner vehicle turns no tighter than its turn radius and the outer one no faster than
its top speed, and one pair of centre speeds for all. A rigid body keeps its distances, so
such transits cannot break separation. Gaps whose planned path must stay (`frozen`) are
re-timed by a common time-warp (`_Warp`), which keeps every distance the plan had. Loiters are whole laps of
circles tangent to each run-in line at its start, flown in step by every waiting vehicle: a
rigid translation of the lane pattern. Launch and recovery transits are per vehicle; their
separation is restored lazily by ordering departures and arrivals (`ordered_events`).

Constraints are kept in named groups so that, when IPOPT cannot meet them, the message says
which vehicle, which pass and why. Style after python-control's `optimal` module: a problem
object, a result object and one convenience call, `solve_timing(layouts, fleet)`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from fleetplan.errors import UserError
from fleetplan.spec import FleetSection
from fleetplan.timing.dubins import all_paths
from fleetplan.timing.energy import best_range_speed_mps, power_w
from fleetplan.timing.gaps import Gap, VehicleLayout
from fleetplan.timing.paths import LAP_FACTOR, approach_side

# loiter radius range as multiples of the turn radius: tight enough to stay near the lane,
# loose enough that a shared radius fits whole laps into every vehicle's slack
R_MIN_FACTOR, R_REF_FACTOR, R_MAX_FACTOR = 1.0, 1.5, 3.0
SPEED_MARGIN = 1e-4      # m/s kept inside the bounds so rounding never lands a leg outside them
MAX_TURN_DEG = 15.0      # arcs become chords every 15 degrees
CHORD = math.sin(math.radians(MAX_TURN_DEG) / 2) / (math.radians(MAX_TURN_DEG) / 2)
RIGID_TOL_M = 0.05
_FREE_HEADINGS = np.radians(np.arange(0.0, 360.0, 30.0))


@dataclass(frozen=True)
class GapSolution:
    gap: Gap
    points: np.ndarray           # (n, 2) north, east vertices from gap start to gap end
    seg_speed: np.ndarray        # (n - 1,) m/s on each piece
    depart_t: float              # when the vehicle leaves the gap's start point
    laps: int = 0                # loiter laps at the gap's end before the run-in
    lap_radius_m: float = 0.0
    loiter_speed_mps: float = 0.0
    side: int = 1                # +1 loiter turning to starboard, -1 to port
    # a gap kept on its planned path and only re-timed: its rows (t, north, east, depth, speed,
    # leg) from the gap's start up to, not including, its end, and its arrival time
    rows: tuple = ()
    rows_arrive_t: float | None = None

    @property
    def seg_m(self) -> np.ndarray:
        return np.hypot(*np.diff(self.points, axis=0).T)

    @property
    def transit_m(self) -> float:
        return float(self.seg_m.sum())

    @property
    def transit_s(self) -> float:
        return float(np.sum(self.seg_m / self.seg_speed))

    @property
    def arrive_t(self) -> float:
        if self.rows_arrive_t is not None:
            return self.rows_arrive_t
        return self.depart_t + self.transit_s


@dataclass(frozen=True)
class TimingResult:
    success: bool
    status: str
    objective: float             # J (+ the survey-time term when weighted)
    energy_j: dict[str, float]   # per vehicle over its gaps (fixed legs not included)
    iterations: int
    solve_s: float
    gaps: tuple[GapSolution, ...]
    message: str = ""
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class _Group:
    """A named set of constraints g(x) in [lb, ub], for diagnosing an infeasible solve."""

    describe: str
    expr: object
    lb: float
    ub: float


@dataclass
class _Unit:
    """Gaps flown on one centre path: one gap (a single vehicle) or a rigid formation."""

    gaps: list[Gap]
    poses: np.ndarray            # (m, 3) centre north, east, heading at vertices
    piece_m: np.ndarray          # (m - 1,) centre arc length of each piece
    piece_side: np.ndarray       # (m - 1,) 0 straight, +1 / -1 turning
    radius_m: float
    slots: np.ndarray            # (k, 2) along, starboard offsets of each vehicle from the centre

    @property
    def climb(self) -> float:
        """3-D over horizontal length: a transit that changes depth flies a little faster."""
        g = self.gaps[0]
        L = float(self.piece_m.sum())
        return math.sqrt(1.0 + ((g.end.depth - g.start.depth) / L) ** 2) if L > 0 else 1.0

    @property
    def kind(self) -> str:
        return self.gaps[0].kind

    def length(self, side: int) -> float:
        return float(self.piece_m[self.piece_side == side].sum())

    def speed_ratio(self, side: int) -> np.ndarray:
        """Each vehicle's speed over the centre's on turns to `side` (rigid rotation)."""
        a, q = self.slots[:, 0], self.slots[:, 1]
        return np.hypot(a, self.radius_m - side * q) / self.radius_m


@lru_cache(maxsize=4096)
def _centre_paths(start, end, radius_m):
    """Candidate centre paths, shortest first; a nan heading (launch, recovery) is free. Cached:
    the optimiser's rounds re-solve the same geometry."""
    cands = []
    for hs in (_FREE_HEADINGS if math.isnan(start[2]) else [start[2]]):
        for he in (_FREE_HEADINGS if math.isnan(end[2]) else [end[2]]):
            cands += all_paths((start[0], start[1], float(hs)), (end[0], end[1], float(he)), radius_m)
    return tuple(sorted(cands, key=lambda p: p.length_m))


def _clear(paths: list[np.ndarray], zones) -> bool:
    """All polylines inside the operating area and out of every keep-out zone."""
    if zones is None:
        return True
    from shapely.geometry import LineString
    area, keep_out = zones
    for pts in paths:
        if len(pts) < 2:
            continue
        line = LineString(pts)
        if area is not None and not area.covers(line):
            return False
        if any(z.intersects(line) for z in keep_out):
            return False
    return True


def _pick_path(start, end, radius_m, slots, zones):
    """(poses, lengths, sides) of the shortest candidate whose every vehicle path is clear, or None."""
    for p in _centre_paths(start, end, radius_m):
        poses, lengths, sides = p.samples(MAX_TURN_DEG)
        if zones is None:
            return poses, lengths, sides
        th = poses[:, 2]
        uu = np.column_stack([np.cos(th), np.sin(th)])
        ss = np.column_stack([-np.sin(th), np.cos(th)])
        paths = [poses[:, :2] + a * uu + q * ss for a, q in slots]
        if _clear(paths, zones):
            return poses, lengths, sides
    return None


def _rigid_slots(gaps: list[Gap]) -> np.ndarray | None:
    """Body-frame slots if the gaps' ends are one rigid pattern at both ends, else None."""
    if len(gaps) < 2:
        return None
    ha, hb = gaps[0].start.heading_rad, gaps[0].end.heading_rad
    if any(abs(math.remainder(g.start.heading_rad - ha, 2 * math.pi)) > 1e-3 or
           abs(math.remainder(g.end.heading_rad - hb, 2 * math.pi)) > 1e-3 for g in gaps):
        return None
    A = np.array([[g.start.north, g.start.east] for g in gaps])
    B = np.array([[g.end.north, g.end.east] for g in gaps])
    ua, sa = np.array([math.cos(ha), math.sin(ha)]), np.array([-math.sin(ha), math.cos(ha)])
    ub, sb = np.array([math.cos(hb), math.sin(hb)]), np.array([-math.sin(hb), math.cos(hb)])
    dA, dB = A - A.mean(0), B - B.mean(0)
    slots = np.column_stack([dA @ ua, dA @ sa])
    if np.max(np.abs(dB - (slots[:, :1] * ub + slots[:, 1:] * sb))) > RIGID_TOL_M:
        return None
    return slots


def _formation_radius(slots: np.ndarray, fleet: FleetSection) -> float:
    """Centre turn radius: inner vehicle no tighter than the turn radius, speeds within range."""
    vmin, _, vmax = fleet.speed_mps
    ratio_ok = 0.9 * CHORD * vmax / vmin
    rho = fleet.turn_radius_m + float(np.max(np.abs(slots[:, 1])))
    for _ in range(10000):
        r = [np.hypot(slots[:, 0], rho - s * slots[:, 1]) for s in (1, -1)]
        lo, hi = min(x.min() for x in r), max(x.max() for x in r)
        if lo >= fleet.turn_radius_m and hi / lo <= ratio_ok:
            return rho
        rho += 0.25
    raise UserError("the formation is too wide to turn within the speed range", key="fleet.speed_mps")


def rigid_groups(layouts: tuple[VehicleLayout, ...]) -> tuple[set, set]:
    """(groups of between-pass gaps flown as a rigid formation, those that are not)."""
    between: dict[tuple, list[Gap]] = {}
    for lay in layouts:
        for g in lay.gaps:
            if g.kind == "between":
                between.setdefault(g.group, []).append(g)
    rigid = {k for k, gs in between.items() if len(gs) > 1 and _rigid_slots(gs) is not None}
    loose = {k for k, gs in between.items() if len(gs) > 1 and k not in rigid}
    return rigid, loose


def build_units(layouts: tuple[VehicleLayout, ...], fleet: FleetSection,
                frozen: frozenset = frozenset(), zones=None, blocked: set | None = None,
                individual: frozenset = frozenset()) -> list[_Unit]:
    """Centre paths for every gap whose group is not in `frozen` (kept as planned).

    `zones` = (operating area or None, keep-out polygons) in (north, east): a path is the
    shortest candidate clear of them; a gap with no clear candidate adds its group to `blocked`.
    """
    blocked = set() if blocked is None else blocked
    units: list[_Unit] = []
    between: dict[tuple, list[Gap]] = {}
    for lay in layouts:
        for g in lay.gaps:
            if g.group in frozen:
                continue
            if g.kind == "between":
                between.setdefault((g.prev_pass, g.next_pass, round(g.start.t, 2), round(g.end.t, 2)), []).append(g)
            else:
                u = _single(g, fleet, zones)
                if u is None:
                    blocked.add(g.group)
                else:
                    units.append(u)
    for gaps in between.values():
        slots = None if gaps[0].group in individual else _rigid_slots(gaps)
        if slots is None:
            singles = [_single(g, fleet, zones) for g in gaps]
            if any(u is None for u in singles):
                blocked.add(gaps[0].group)
            else:
                units.extend(singles)
            continue
        rho = _formation_radius(slots, fleet)
        A = np.mean([[g.start.north, g.start.east] for g in gaps], axis=0)
        B = np.mean([[g.end.north, g.end.east] for g in gaps], axis=0)
        got = _pick_path((A[0], A[1], gaps[0].start.heading_rad), (B[0], B[1], gaps[0].end.heading_rad),
                         rho, tuple(map(tuple, slots)), zones)
        if got is None:
            blocked.add(gaps[0].group)
            continue
        units.append(_Unit(gaps, *got, rho, slots))
    return [u for u in units if u.gaps[0].group not in blocked]


@dataclass
class _Warp:
    """A group of gaps kept on their planned paths and re-timed by one common time-warp.

    Every vehicle of the group is at the same place at warped time phi(t) as it was at t, so
    every distance between them is what the closed-form plan had: separation is kept exactly.
    The warp rate on each slice between consecutive waypoint times is a decision variable.
    """

    gaps: list[Gap]
    anchor_t: float              # the time the warp leaves fixed (common start, or common end for launch)
    s: np.ndarray                # (K + 1,) slice boundaries, original times
    speed: np.ndarray            # (V, K) flown speed of each vehicle in each slice, nan when not in the gap
    pos: np.ndarray              # (V, K + 1, 3) north, east, depth at the boundaries
    legs: list[list[str]]        # (V, K) leg names

    @property
    def kind(self) -> str:
        return self.gaps[0].kind


def build_warp(gaps: list[Gap], layouts: tuple[VehicleLayout, ...]) -> _Warp | None:
    """The warp of a kept group, or None when its vehicles share no common anchor time."""
    kind = gaps[0].kind
    by_name = {lay.vehicle.name: lay for lay in layouts}
    pieces = []
    for g in gaps:
        lay = by_name[g.vehicle]
        w = lay.vehicle.waypoints
        if kind == "launch":
            seg = w[:lay.blocks[0].first + 1]
        elif kind == "recover":
            seg = w[lay.blocks[-1].last:]
        else:
            seg = [x for x in w if g.start.t - 1e-9 <= x.t <= g.end.t + 1e-9]
        pieces.append(seg)
    starts = np.array([p[0].t for p in pieces])
    ends = np.array([p[-1].t for p in pieces])
    if kind == "launch":
        if np.ptp(ends) > 1e-6:
            return None
        anchor = float(ends[0])
    else:
        if np.ptp(starts) > 1e-6 or (kind == "between" and np.ptp(ends) > 1e-6):
            return None
        anchor = float(starts[0])
    s = np.unique(np.concatenate([[x.t for x in p] for p in pieces]))
    K = len(s) - 1
    speed = np.full((len(pieces), K), np.nan)
    pos = np.full((len(pieces), K + 1, 3), np.nan)
    legs = [["transit"] * K for _ in pieces]
    mid = 0.5 * (s[:-1] + s[1:])
    for i, p in enumerate(pieces):
        t = np.array([x.t for x in p])
        xyz = np.array([[x.north, x.east, x.depth] for x in p])
        on = (s >= t[0] - 1e-9) & (s <= t[-1] + 1e-9)
        for c in range(3):
            pos[i, on, c] = np.interp(s[on], t, xyz[:, c])
        # 3-D: a leg that dives or climbs is flown faster than its horizontal speed
        flown = np.sqrt(np.sum(np.diff(xyz, axis=0) ** 2, axis=1)) / np.maximum(np.diff(t), 1e-12)
        j = np.clip(np.searchsorted(t, mid, side="right") - 1, 0, len(t) - 2)
        act = (mid > t[0]) & (mid < t[-1])
        speed[i, act] = flown[j[act]]
        for k in np.flatnonzero(act):
            legs[i][k] = p[j[k]].leg
    return _Warp(gaps, anchor, s, speed, pos, legs)


def _single(g: Gap, fleet: FleetSection, zones=None) -> _Unit | None:
    got = _pick_path((g.start.north, g.start.east, g.start.heading_rad),
                     (g.end.north, g.end.east, g.end.heading_rad), fleet.turn_radius_m, ((0.0, 0.0),), zones)
    if got is None:
        return None
    return _Unit([g], *got, fleet.turn_radius_m, np.zeros((1, 2)))


def speed_bounds(u: _Unit, fleet: FleetSection, side: int) -> tuple[float, float]:
    """Bounds on a unit's centre speed (straights: side 0) that keep every vehicle in [vmin, vmax]."""
    vmin, vmax = fleet.speed_mps[0] + SPEED_MARGIN, (fleet.speed_mps[2] - SPEED_MARGIN) / u.climb
    if side == 0:
        return vmin, vmax
    r = u.speed_ratio(side)
    return vmin / (CHORD * r.min()), vmax / r.max()


def fastest_s(u: _Unit, fleet: FleetSection) -> float:
    return sum(u.length(s) / speed_bounds(u, fleet, s)[1] for s in (0, 1, -1) if u.length(s) > 0)


def slowest_s(u: _Unit, fleet: FleetSection) -> float:
    return sum(u.length(s) / speed_bounds(u, fleet, s)[0] for s in (0, 1, -1) if u.length(s) > 0)


class TimingProblem:
    """The timing problem of a whole fleet for a fixed ship schedule.

    `layouts` come from `gaps.plan_layouts(plan)` (or a shifted copy from the ship schedule);
    `t_earliest` bounds departures from launch (default: the plan's first waypoint time);
    `frozen` lists gap groups (`Gap.group`) kept exactly as the closed-form plan flies them
    (when a lazy separation fix cannot be met any other way); `zones` = (operating area,
    keep-out polygons) in (north, east) that every new path must respect;
    `individual` lists between-pass groups whose vehicles each fly their own shortest path
    instead of the rigid formation's (cheaper, but only if they keep clear of each other);
    `calibration_shift_bounds` (lo, hi) lets the calibration circles (flown by all vehicles at
    once, away from the ship) move in time by one shift within those bounds, so the launch and
    the transit to the first pass can take the time they need; `time_weight_w` prices a second of mission span (first departure to last recovery) in
    watts, trading energy for an earlier finish; `ordered_events` are lazy separation
    constraints: (vehicle a, vehicle b, kind, s) with kind "launch" or "recover" puts a's
    departure (arrival) at least s seconds before b's.
    """

    def __init__(self, layouts: tuple[VehicleLayout, ...], fleet: FleetSection, *,
                 t_earliest: float | None = None, time_weight_w: float = 0.0,
                 ordered_events: tuple[tuple[str, str, str, float], ...] = (),
                 frozen: frozenset = frozenset(), zones=None,
                 calibration_shift_bounds: tuple[float, float] | None = None,
                 individual: frozenset = frozenset(), max_iter: int = 500) -> None:
        self.layouts = tuple(lay for lay in layouts if lay.gaps)
        self.fleet = fleet
        self.time_weight_w = float(time_weight_w)
        self.ordered_events = tuple(ordered_events)
        self.calibration_shift_bounds = calibration_shift_bounds
        vmin, _, vmax = fleet.speed_mps
        self.vmin, self.vmax = vmin + SPEED_MARGIN, vmax - SPEED_MARGIN
        self.radius_m = fleet.turn_radius_m
        starts = [lay.vehicle.waypoints[0].t for lay in layouts if lay.vehicle.waypoints]
        self.t_earliest = (min(starts) if starts else 0.0) if t_earliest is None else float(t_earliest)
        blocked: set = set()
        self.units = build_units(self.layouts, fleet, frozenset(frozen), zones, blocked, frozenset(individual))
        # a gap with no path clear of the area and keep-out zones keeps its planned path
        self.frozen = frozenset(frozen) | blocked
        kept: dict[tuple, list[Gap]] = {}
        for lay in self.layouts:
            for g in lay.gaps:
                if g.group in self.frozen:
                    kept.setdefault(g.group, []).append(g)
        self.warps = [w for w in (build_warp(gs, self.layouts) for gs in kept.values()) if w is not None]
        self._precheck()
        self._laps = self._choose_laps()
        self._build(max_iter)

    def _speed_bounds(self, u: _Unit, side: int) -> tuple[float, float]:
        return speed_bounds(u, self.fleet, side)

    def _fastest_s(self, u: _Unit) -> float:
        return fastest_s(u, self.fleet)

    def _slowest_s(self, u: _Unit) -> float:
        return slowest_s(u, self.fleet)

    def _precheck(self) -> None:
        """Feasibility that needs no solver: each message names the vehicle, the pass and why."""
        for u in self.units:
            g = u.gaps[0]
            fast = self._fastest_s(u)
            L = float(u.piece_m.sum())
            who = g.describe() if len(u.gaps) == 1 else \
                f"the formation ({', '.join(x.vehicle for x in u.gaps)})'s transit from pass " \
                f"{g.prev_pass}'s run-out to pass {g.next_pass}'s run-in"
            if g.kind == "between" and fast > g.duration_s + 1e-6:
                err = UserError(
                    f"{who} is infeasible: its shortest turn-feasible path is {L:.0f} m, which takes "
                    f"{fast:.0f} s at the maximum speed {self.fleet.speed_mps[2]:g} m/s, but only "
                    f"{g.duration_s:.0f} s are available", key="fleet.speed_mps")
                err.group = g.group     # the optimiser may keep this gap's planned path instead
                raise err
            if g.kind == "launch" and g.end.t - fast < self.t_earliest - 1e-6:
                err = UserError(
                    f"{who} is infeasible: {L:.0f} m at the maximum speed {self.fleet.speed_mps[2]:g} m/s "
                    f"needs a departure {self.t_earliest - (g.end.t - fast):.0f} s before the plan starts",
                    key="fleet.launch")
                err.group = g.group
                raise err
        for lay in self.layouts:
            t0, t1 = lay.vehicle.waypoints[0].t, lay.vehicle.waypoints[-1].t
            for u in self.units:
                if lay.vehicle.name in [g.vehicle for g in u.gaps]:
                    if u.kind == "launch":
                        t0 = u.gaps[0].end.t - self._fastest_s(u)
                    elif u.kind == "recover":
                        t1 = u.gaps[0].start.t + self._fastest_s(u)
            if t1 - t0 > self.fleet.endurance_s + 1e-6:
                raise UserError(
                    f"{lay.vehicle.name} cannot fly the plan within its endurance: even at the "
                    f"maximum speed the mission lasts {t1 - t0:.0f} s, more than endurance_s = "
                    f"{self.fleet.endurance_s:g} s", key="fleet.endurance_s")

    def _choose_laps(self) -> list[int]:
        """Whole loiter laps per transit: for each pass, one lap period P shared by every vehicle
        waiting for it (so they circle in step), and per transit the lap count that leaves the
        slowest transit its speeds allow. P is searched on a grid for the least estimated
        energy; IPOPT then refines the radius, the loiter speed and every speed continuously.
        """
        f = self.fleet
        laps = [0] * len(self.units)
        key = lambda u: u.gaps[0].next_pass if u.gaps[0].next_pass is not None else -1  # noqa: E731
        groups: dict[int, list[int]] = {}
        for i, u in enumerate(self.units):
            if u.kind == "between" and u.gaps[0].duration_s > self._slowest_s(u) + 1e-6:
                groups.setdefault(key(u), []).append(i)
        r_lo, r_hi = R_MIN_FACTOR * self.radius_m, R_MAX_FACTOR * self.radius_m
        vl_lo = self.vmin / CHORD
        for members in groups.values():
            best = None
            for P in np.geomspace(LAP_FACTOR * r_lo / self.vmax, LAP_FACTOR * r_hi / vl_lo, 160):
                R = min(r_hi, max(r_lo, P * vl_lo / LAP_FACTOR))
                vl = LAP_FACTOR * R / P
                if not (vl_lo - 1e-9 <= vl <= self.vmax + 1e-9):
                    continue
                cost, ns = 0.0, []
                for i in members:
                    u = self.units[i]
                    T, fast, slow = u.gaps[0].duration_s, self._fastest_s(u), self._slowest_s(u)
                    n = max(0, math.ceil((T - slow) / P - 1e-9))
                    tau = T - n * P
                    if tau < fast - 1e-6:
                        cost = math.inf
                        break
                    L = float(u.piece_m.sum())
                    v = L / tau if tau > 0 else self.vmin
                    cost += len(u.gaps) * (power_w(v, f) * tau + power_w(vl, f) * n * P)
                    ns.append(n)
                if best is None or cost < best[0]:
                    best = (cost, ns)
            if best is None or not math.isfinite(best[0]):
                # no shared period fits every vehicle: let IPOPT report the vehicle that cannot
                lap_s = LAP_FACTOR * R_REF_FACTOR * self.radius_m / self.vmin
                best = (0.0, [max(1, math.ceil((self.units[i].gaps[0].duration_s - self._slowest_s(self.units[i]))
                                               / lap_s - 1e-9)) for i in members])
            for i, n in zip(members, best[1]):
                laps[i] = n
        return laps

    def _build(self, max_iter: int) -> None:
        f, opti = self.fleet, ca.Opti()
        self.opti = opti
        groups: list[_Group] = []
        key = lambda g: g.next_pass if g.next_pass is not None else -1  # noqa: E731
        keys = sorted({key(u.gaps[0]) for u, n in zip(self.units, self._laps) if n > 0})
        self._loiter = {}
        for k in keys:
            R, vl = opti.variable(), opti.variable()
            opti.subject_to(opti.bounded(R_MIN_FACTOR * self.radius_m, R, R_MAX_FACTOR * self.radius_m))
            opti.subject_to(opti.bounded(self.vmin / CHORD, vl, self.vmax))
            opti.set_initial(R, R_REF_FACTOR * self.radius_m)
            opti.set_initial(vl, self.vmin / CHORD)
            self._loiter[k] = (R, vl)
        self._sides = {k: approach_side([g for u, n in zip(self.units, self._laps) if n > 0 and key(u.gaps[0]) == k
                                         for g in u.gaps]) for k in keys}
        if self.calibration_shift_bounds is not None:
            dc = opti.variable()
            opti.subject_to(opti.bounded(*self.calibration_shift_bounds, dc))
            opti.set_initial(dc, 0.0)
        else:
            dc = 0.0
        self._dc = dc
        # a gap next to a calibration block moves (and stretches) with the shift
        moved_end = lambda g: dc if g.next_pass is None and g.kind != "recover" else 0.0  # noqa: E731
        moved_start = lambda g: dc if g.prev_pass is None and g.kind == "between" else 0.0  # noqa: E731
        self._moved_start = moved_start
        self._moved_end = moved_end
        v_star = best_range_speed_mps(f)
        self._speeds: list[dict[int, object]] = []
        energy: dict[str, object] = {lay.vehicle.name: 0.0 for lay in self.layouts}
        t_first, t_last, event = {}, {}, {}
        # every transit speed in one vector: one bound constraint instead of hundreds
        slots = [(ui, side) for ui, u in enumerate(self.units) for side in (0, 1, -1) if u.length(side) > 0]
        bounds = np.array([self._speed_bounds(self.units[ui], side) for ui, side in slots]).reshape(-1, 2)
        for (ui, side), (lo, hi) in zip(slots, bounds):
            if lo > hi:
                raise UserError(f"{self.units[ui].gaps[0].describe()}: the formation cannot turn within "
                                f"the speed range", key="fleet.speed_mps")
        V = opti.variable(len(slots)) if slots else None
        if slots:
            opti.subject_to(opti.bounded(ca.DM(bounds[:, 0]), V, ca.DM(bounds[:, 1])))
        index = {key_: j for j, key_ in enumerate(slots)}
        v_init = np.zeros(len(slots))
        eq_lhs, ge_lhs = [], []
        for ui, (u, n) in enumerate(zip(self.units, self._laps)):
            g = u.gaps[0]
            sp: dict[int, object] = {}
            dur = 0
            for side in (0, 1, -1):
                L = u.length(side)
                if L <= 0:
                    continue
                v = V[index[(ui, side)]]
                sp[side] = v
                dur = dur + L / v
                ratio = np.ones(len(u.gaps)) if side == 0 else u.speed_ratio(side)
                for gi, rr in zip(u.gaps, ratio):
                    energy[gi.vehicle] = energy[gi.vehicle] + power_w(v * rr, f) * L / v
            self._speeds.append(sp)
            if g.kind == "between":
                lap_t = 0
                if n > 0:
                    R, vl = self._loiter[key(g)]
                    lap_t = n * LAP_FACTOR * R / vl
                    for gi in u.gaps:
                        energy[gi.vehicle] = energy[gi.vehicle] + power_w(vl, f) * lap_t
                arrive = dur + lap_t
                duration = g.duration_s + moved_end(g) - moved_start(g)
                eq_lhs.append(arrive - duration)
                who = g.describe() if len(u.gaps) == 1 else \
                    f"the formation ({', '.join(x.vehicle for x in u.gaps)}) from pass {g.prev_pass}'s run-out"
                groups.append(_Group(f"{who} cannot reach pass {g.next_pass}'s run-in on time "
                                     f"({g.duration_s:.0f} s for {u.piece_m.sum():.0f} m)",
                                     arrive - duration, 0.0, 0.0))
                guess = u.piece_m.sum() / max(1e-3, g.duration_s - n * LAP_FACTOR * R_REF_FACTOR * self.radius_m / self.vmin)
                for side in sp:
                    lo, hi = bounds[index[(ui, side)]]
                    v_init[index[(ui, side)]] = float(np.clip(guess, lo, hi))
            else:
                for side in sp:
                    lo, hi = bounds[index[(ui, side)]]
                    v_init[index[(ui, side)]] = float(np.clip(v_star, lo, hi))
                if g.kind == "launch":
                    dep = g.end.t + moved_end(g) - dur
                    ge_lhs.append(dep - self.t_earliest)
                    groups.append(_Group(f"{g.describe()} would have to leave before the plan starts",
                                         dep - self.t_earliest, 0.0, math.inf))
                    t_first[g.vehicle] = event[(g.vehicle, "launch")] = dep
                else:
                    t_last[g.vehicle] = event[(g.vehicle, "recover")] = g.start.t + dur
        if eq_lhs:
            opti.subject_to(ca.vertcat(*eq_lhs) == 0)
        if ge_lhs:
            opti.subject_to(ca.vertcat(*ge_lhs) >= 0)
        if slots:
            opti.set_initial(V, v_init)
        self._warp_vars = []
        for w in self.warps:
            lam = opti.variable(len(w.s) - 1)
            self._warp_vars.append(lam)
            ds = np.diff(w.s)
            active = ~np.isnan(w.speed)
            vmax_k = np.nanmax(np.where(active, w.speed, np.nan), axis=0)
            vmin_k = np.nanmin(np.where(active, w.speed, np.nan), axis=0)
            lo = np.where(np.isnan(vmax_k), 1.0, vmax_k / self.vmax)
            hi = np.where(np.isnan(vmin_k), 1.0, vmin_k / self.vmin)
            # rounding in the plan's own speeds must not make the plan as it was infeasible
            lo = np.where(lo > hi, np.minimum(lo, np.maximum(hi, 1.0)), lo)
            opti.subject_to(opti.bounded(lo, lam, hi))
            opti.set_initial(lam, 1.0)
            for i, g in enumerate(w.gaps):
                a = active[i]
                v3 = np.where(a, np.nan_to_num(w.speed[i]) ** 3, 0.0)
                energy[g.vehicle] = energy[g.vehicle] + ca.dot(
                    ca.DM(np.where(a, ds, 0.0)), f.hotel_power_w * lam + f.drag_k * ca.DM(v3) / lam ** 2)
                span = ca.dot(ca.DM(np.where(a, ds, 0.0)), lam)
                if w.kind == "launch":
                    dep = w.anchor_t + moved_end(g) - span
                    opti.subject_to(dep >= self.t_earliest)
                    groups.append(_Group(f"{g.describe()} would have to leave before the plan starts",
                                         dep - self.t_earliest, 0.0, math.inf))
                    t_first[g.vehicle] = event[(g.vehicle, "launch")] = dep
                elif w.kind == "recover":
                    t_last[g.vehicle] = event[(g.vehicle, "recover")] = w.anchor_t + span
            if w.kind == "between":
                total = ca.dot(ca.DM(ds), lam)
                g = w.gaps[0]
                duration = g.duration_s + moved_end(g) - moved_start(g)
                opti.subject_to(total == duration)
                groups.append(_Group(f"the transits from {g.describe().split(' from ')[-1]} cannot keep their time",
                                     total - duration, 0.0, 0.0))
        self._energy_expr = energy
        for a, b, kind, dt in self.ordered_events:
            if (a, kind) not in event or (b, kind) not in event:
                continue
            what = "leave launch" if kind == "launch" else "reach recovery"
            gap = event[(b, kind)] - event[(a, kind)]
            opti.subject_to(gap >= dt)
            groups.append(_Group(f"{a} and {b} cannot {what} {dt:.0f} s apart to keep "
                                 f"{f.min_separation_m:g} m from each other", gap, dt, math.inf))
        spans = []
        for lay in self.layouts:
            name = lay.vehicle.name
            t0 = t_first.get(name, lay.vehicle.waypoints[0].t)
            t1 = t_last.get(name, lay.vehicle.waypoints[-1].t)
            if isinstance(t0, float) and isinstance(t1, float):
                continue
            opti.subject_to(t1 - t0 <= f.endurance_s)
            groups.append(_Group(f"{name} would exceed its endurance of {f.endurance_s:g} s",
                                 t1 - t0, -math.inf, f.endurance_s))
            spans.append((t0, t1))
        objective = ca.MX(0)
        for e in energy.values():
            objective = objective + e
        if self.time_weight_w > 0 and spans:
            t_start, t_end = opti.variable(), opti.variable()
            for t0, t1 in spans:
                opti.subject_to(t_start <= t0)
                opti.subject_to(t_end >= t1)
            opti.set_initial(t_start, min(lay.vehicle.waypoints[0].t for lay in self.layouts))
            opti.set_initial(t_end, max(lay.vehicle.waypoints[-1].t for lay in self.layouts))
            objective = objective + self.time_weight_w * (t_end - t_start)
        # scale so IPOPT sees numbers near one
        longest = max((u.gaps[0].duration_s for u in self.units), default=1.0)
        self._scale = max(1.0, f.hotel_power_w * max(1, len(self.layouts)) * max(longest, 1.0))
        opti.minimize(objective / self._scale)
        self._objective = objective
        self._groups = groups
        opti.solver("ipopt", {"expand": True, "print_time": False},
                    {"print_level": 0, "sb": "yes", "max_iter": max_iter, "tol": 1e-10})

    def solve(self) -> TimingResult:
        if not self.units and not self.warps:
            return TimingResult(True, "nothing to optimise", 0.0, {}, 0, 0.0, ())
        t0 = time.perf_counter()
        try:
            sol = self.opti.solve()
        except RuntimeError:
            sol = None
        wall = time.perf_counter() - t0
        stats = self.opti.stats()
        status = str(stats.get("return_status", "unknown"))
        if sol is None:
            raise UserError(self._diagnose(status))
        return self._result(sol, status, int(stats.get("iter_count", 0)), wall)

    def _diagnose(self, status: str) -> str:
        worst, worst_v = None, 1e-6
        for grp in self._groups:
            val = float(np.max(np.atleast_1d(self.opti.debug.value(grp.expr))))
            viol = max(grp.lb - val, val - grp.ub, 0.0)
            if viol > worst_v:
                worst, worst_v = grp, viol
        if worst is None:
            # the last iterate meets every named group: name the tightest one instead
            tight = min(self._groups, key=lambda grp: min(
                float(np.min(np.atleast_1d(self.opti.debug.value(grp.expr)))) - grp.lb,
                grp.ub - float(np.max(np.atleast_1d(self.opti.debug.value(grp.expr)))))
                if grp.lb != grp.ub else math.inf, default=None)
            if tight is None:
                return f"the timing optimiser stopped ({status}); plan with --no-optimise"
            return f"infeasible timing: {tight.describe} (IPOPT: {status})"
        return f"infeasible timing: {worst.describe} (IPOPT: {status})"

    def _result(self, sol, status, iters, wall) -> TimingResult:
        val = lambda x: float(sol.value(x)) if isinstance(x, ca.MX) else float(x)  # noqa: E731
        out = []
        for u, n, sp in zip(self.units, self._laps, self._speeds):
            vc = {side: val(v) for side, v in sp.items()}
            centre_t = np.concatenate([[0.0], np.cumsum(u.piece_m / np.array([vc[s] for s in u.piece_side]))]) \
                if len(u.piece_m) else np.zeros(1)
            kw = {}
            if n > 0:
                k = u.gaps[0].next_pass if u.gaps[0].next_pass is not None else -1
                R, vl = self._loiter[k]
                kw = dict(laps=n, lap_radius_m=val(R), loiter_speed_mps=val(vl), side=self._sides[k])
            th = u.poses[:, 2]
            uu = np.column_stack([np.cos(th), np.sin(th)])
            ss = np.column_stack([-np.sin(th), np.cos(th)])
            for g, (a, q) in zip(u.gaps, u.slots):
                pts = u.poses[:, :2] + a * uu + q * ss
                pts[0] = (g.start.north, g.start.east)
                pts[-1] = (g.end.north, g.end.east)
                seg = np.hypot(*np.diff(pts, axis=0).T)
                speed = seg / np.maximum(np.diff(centre_t), 1e-9)
                dep = g.end.t + val(self._moved_end(g)) - centre_t[-1] if g.kind == "launch" \
                    else g.start.t + val(self._moved_start(g))
                out.append(GapSolution(g, pts, speed, dep, **kw))
        for w, lam in zip(self.warps, self._warp_vars):
            rate = np.atleast_1d(np.array(sol.value(lam), float)).ravel()
            ds = np.diff(w.s) * rate
            g0 = w.gaps[0]
            if w.kind == "launch":
                tb = w.anchor_t + val(self._moved_end(g0)) - np.concatenate([np.cumsum(ds[::-1])[::-1], [0.0]])
            else:
                tb = w.anchor_t + val(self._moved_start(g0)) + np.concatenate([[0.0], np.cumsum(ds)])
            for i, g in enumerate(w.gaps):
                act = np.flatnonzero(~np.isnan(w.speed[i]))
                if len(act) == 0:
                    continue
                rows = tuple((float(tb[k]), *map(float, w.pos[i, k]), float(w.speed[i, k] / rate[k]), w.legs[i][k])
                             for k in act)
                last = int(act[-1]) + 1
                out.append(GapSolution(g, np.zeros((1, 2)), np.zeros(0), float(tb[act[0]]),
                                       rows=rows, rows_arrive_t=float(tb[last])))
        energy = {name: val(e) for name, e in self._energy_expr.items()}
        return TimingResult(True, status, val(self._objective), energy, iters, wall, tuple(out),
                            extra={"calibration_shift_s": val(self._dc)})


def solve_timing(layouts: tuple[VehicleLayout, ...], fleet: FleetSection, **kw) -> TimingResult:
    """Build and solve the fleet's timing problem in one call."""
    return TimingProblem(layouts, fleet, **kw).solve()
