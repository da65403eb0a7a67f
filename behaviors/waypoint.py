"""BHV_Waypoint: traverse a list of points (MOOS's BHV_Waypoint + WaypointEngine).

A point is reached when the vehicle comes within `capture_radius`, or within `slip_radius`
(`nm_radius`) and starts to open the range again, or (with `capture_line`) crosses the line
through the point square to the leg.  `lead` steers to a track point that distance ahead of the
vehicle's perpendicular on the leg (the paper's look-ahead steering, Fig. 3); `lead_damper`
lengthens the lead up to 3x near the trackline so the vehicle does not snake.  `order = reverse`,
`repeat = N|forever`; `wptflag`s post on every arrival, `cycleflag`s at the end of each pass,
`endflag`s at the end.  Objective: MOOS's course ZAIC (peak at the track point, a little
preference for the present heading) coupled 50/50 with a speed ZAIC peaked at `speed`.
"""

from __future__ import annotations

import math

import numpy as np

from behaviors.behavior import Behavior, Flag, parse_bool, rel_bearing_deg
from behaviors.blackboard import is_number
from behaviors.geometry import parse_point, parse_points, perp_point_on_line, project
from behaviors.logic import Condition
from behaviors.objective import Objective, zaic_peak


class WaypointEngine:
    """The arrival logic shared by Waypoint and Loiter."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float]] = []
        self.base_points: list[tuple[float, float]] = []
        self.reverse = False
        self.repeats = 0               # extra passes; -1 forever
        self.capture_radius = 3.0
        self.slip_radius = 15.0
        self.capture_line = False      # False, True or "absolute"
        self.index = 0
        self.cycles = 0
        self.total_hits = 0
        self.capture_hits = 0
        self._prev_dist = None
        self.prev_point: tuple[float, float] | None = None

    def set_points(self, pts) -> None:
        self.base_points = list(pts)
        self._apply_order()
        self.reset()

    def _apply_order(self) -> None:
        self.points = list(reversed(self.base_points)) if self.reverse else list(self.base_points)

    def set_reverse(self, rev: bool) -> None:
        if rev != self.reverse:
            self.reverse = rev
            self._apply_order()
            self.index = 0
            self._prev_dist = None

    def reset(self) -> None:
        self.index = 0
        self.cycles = 0
        self._prev_dist = None

    def __len__(self) -> int:
        return len(self.points)

    @property
    def point(self) -> tuple[float, float]:
        return self.points[self.index]

    def step(self, x: float, y: float) -> str:
        """in-transit | advanced | cycled | completed | empty_seglist (WaypointEngine::setNextWaypoint)."""
        if not self.points:
            return "empty_seglist"
        px, py = self.points[self.index]
        dist = math.hypot(x - px, y - py)
        hit = False
        if self.capture_line != "absolute" and dist < self.capture_radius:
            hit = True
            self.capture_hits += 1
        elif self.capture_line != "absolute" and dist < self.slip_radius and \
                self._prev_dist is not None and dist > self._prev_dist:
            hit = True
        elif self.capture_line and self.prev_point is not None:
            ax, ay = self.prev_point
            # crossed the line through the point square to the leg: beyond it along the leg
            lx, ly = px - ax, py - ay
            if (lx or ly) and ((x - px) * lx + (y - py) * ly) > 0:
                hit = True
        self._prev_dist = dist
        if not hit:
            return "in-transit"
        self.total_hits += 1
        self._prev_dist = None
        self.index += 1
        if self.index < len(self.points):
            return "advanced"
        self.cycles += 1
        if self.repeats >= 0 and self.cycles > self.repeats:
            self.index = len(self.points) - 1
            return "completed"
        self.index = 0
        return "cycled"

    def dist_to_end(self, x: float, y: float) -> float:
        if not self.points:
            return 0.0
        d = math.hypot(x - self.point[0], y - self.point[1])
        for a, b in zip(self.points[self.index:], self.points[self.index + 1:]):
            d += math.hypot(b[0] - a[0], b[1] - a[1])
        return d


def course_speed_objective(beh: Behavior, heading_to_deg: float, speed: float,
                           course_pct: float = 50.0, speed_pct: float = 50.0) -> Objective:
    """MOOS BHV_Waypoint's coupled course/speed ZAICs (kept as two separable pieces)."""
    dom = beh.domain
    crs = zaic_peak(dom.heading_deg, heading_to_deg, 0.0, 180.0, 50.0, 0.0, 100.0, wrap=360.0)
    crs += zaic_peak(dom.heading_deg, beh.osh, 30.0, 180.0, 5.0, 0.0, 20.0, wrap=360.0)  # (a fresh array)
    spd = zaic_peak(dom.speed_mps, speed, speed / 2.0, 1.6, 20.0, 0.0, 100.0)
    # OF_Coupler normalises each function to [0, its weight] before adding them
    return Objective(pwt=beh.pwt, heading=_normalize_new(crs, course_pct, inplace=True),
                     speed=_normalize(spd, speed_pct))


_NORMALIZED: dict = {}    # id(read-only piece), top -> (piece, normalised piece)


def _normalize(u: np.ndarray, top: float) -> np.ndarray:
    if not u.flags.writeable:     # a cached piece (objective.zaic_peak): normalise it once too
        key = (id(u), top)
        hit = _NORMALIZED.get(key)
        if hit is not None and hit[0] is u:
            return hit[1]
        out = _normalize_new(u, top)
        out.flags.writeable = False
        if len(_NORMALIZED) >= 4096:
            _NORMALIZED.clear()
        _NORMALIZED[key] = (u, out)
        return out
    return _normalize_new(u, top)


def _normalize_new(u: np.ndarray, top: float, inplace: bool = False) -> np.ndarray:
    lo, hi = float(_min(u)), float(_max(u))
    if hi - lo <= 0:
        return np.zeros_like(u)
    if inplace:
        u -= lo
        u *= top / (hi - lo)
        return u
    return (u - lo) * (top / (hi - lo))


_min, _max = np.minimum.reduce, np.maximum.reduce    # ndarray.min/max without their wrappers


class Waypoint(Behavior):
    kind = "BHV_Waypoint"
    decides = ("heading", "speed")

    def __init__(self, name: str | None = None, **params) -> None:
        self.engine = WaypointEngine()
        self.speed = 0.0
        self.speed_alt = -1.0
        self.use_alt_speed = False
        self.lead = -1.0
        self.lead_damper = -1.0
        self.lead_to_start = False
        self.lead_conditions: list[Condition] = []
        self.wpt_flags: list[Flag] = []
        self.cycle_flags: list[Flag] = []
        self.wptflag_on_start = False
        self.slow_dist = -1.0
        self.stop_dist = 0.0
        self.var_report = "WPT_STAT"
        self.var_index = "WPT_INDEX"
        self.var_cyindex = "CYCLE_INDEX"
        self.course_pct = 50.0
        self.speed_pct = 50.0
        self._prevpt: tuple[float, float] | None = None
        self._markpt: tuple[float, float] | None = None
        self._wpt_flag_published = False
        self._prev_cycle = 0
        self._prev_index = -1
        self.nextpt = (0.0, 0.0)
        self.trackpt = (0.0, 0.0)
        super().__init__(name, **params)

    def set_param(self, param: str, value: str) -> bool:
        v = value.strip()
        e = self.engine
        if param in ("points", "polygon"):
            e.set_points(parse_points(v))
            self._markpt = None
            return True
        if param == "point":
            e.set_points([parse_point(v)])
            self._markpt = None
            return True
        if param == "speed":
            if not is_number(v) or float(v) < 0:
                return False
            self.speed = float(v)
            return True
        if param == "speed_alt":
            self.speed_alt = float(v)
            return True
        if param == "use_alt_speed":
            b = parse_bool(v)
            self.use_alt_speed = bool(b)
            return b is not None
        if param in ("capture_radius", "radius"):
            e.capture_radius = max(0.0, float(v))
            return True
        if param in ("slip_radius", "nm_radius"):
            e.slip_radius = max(0.0, float(v))
            return True
        if param == "capture_line":
            if v.lower() == "absolute":
                e.capture_line = "absolute"
                return True
            b = parse_bool(v)
            e.capture_line = bool(b)
            return b is not None
        if param == "lead":
            self.lead = float(v)
            return True
        if param == "lead_damper":
            self.lead_damper = float(v)
            return True
        if param == "lead_to_start":
            b = parse_bool(v)
            self.lead_to_start = bool(b)
            return b is not None
        if param == "lead_condition":
            self.lead_conditions.append(Condition(v))
            return True
        if param == "order":
            low = v.lower()
            if low in ("reverse", "reversed"):
                e.set_reverse(True)
            elif low == "normal":
                e.set_reverse(False)
            elif low == "toggle":
                e.set_reverse(not e.reverse)
            else:
                return False
            return True
        if param == "repeat":
            if v.lower() == "forever":
                e.repeats = -1
                return True
            if not is_number(v) or float(v) < 0:
                return False
            e.repeats = int(float(v))
            return True
        if param == "wptflag":
            self.wpt_flags.append(Flag(v))
            return True
        if param == "cycleflag":
            self.cycle_flags.append(Flag(v))
            return True
        if param == "wptflag_on_start":
            b = parse_bool(v)
            self.wptflag_on_start = bool(b)
            return b is not None
        if param == "slow_dist":
            self.slow_dist = float(v)
            return True
        if param == "stop_dist":
            self.stop_dist = float(v)
            return True
        if param in ("wpt_status_var", "wpt_status"):
            self.var_report = v
            return True
        if param in ("wpt_index_var",):
            self.var_index = v
            return True
        if param in ("cycle_index_var",):
            self.var_cyindex = v
            return True
        if param == "crs_spd_zaic_ratio":
            r = float(v)
            if not 1 <= r <= 99:
                return False
            self.course_pct, self.speed_pct = r, 100 - r
            return True
        if param == "currix":
            i = int(float(v))
            if 0 <= i < len(e):
                e.index = i
                return True
            return False
        return super().set_param(param, value)

    def macros(self) -> dict:
        px, py = self._prevpt if self._prevpt else (self.osx, self.osy)
        e = self.engine
        return {"PX": px, "PY": py, "NX": self.nextpt[0], "NY": self.nextpt[1], "X": px, "Y": py,
                "NI": e.index, "IX": e.index, "PI": self._prev_index, "CYCLES": e.cycles,
                "CYCREM": (e.repeats - e.cycles) if e.repeats >= 0 else -1, "WPTS_HIT": e.total_hits,
                "WPTS": len(e), "WPTS_REM": len(e) - e.index, "SPEED": self.speed,
                "SPEED_ALT": self.speed_alt, "USE_SPEED_ALT": self.use_alt_speed}

    def cruise_speed(self) -> float:
        if self.use_alt_speed and self.speed_alt >= 0:
            return self.speed_alt
        return self.speed

    def on_run_state(self):
        e = self.engine
        if len(e) == 0:
            return None
        if not self.update_platform():
            return None
        get = self.bb.get
        lead_allowed = not self.lead_conditions or all(c.evaluate(get) for c in self.lead_conditions)
        this_pt, this_i = e.point, e.index
        reporting = self.var_report.lower() != "silent"
        if self._prevpt is None:
            self._prevpt = (self.osx, self.osy)
        e.prev_point = self._prevpt
        feedback = e.step(self.osx, self.osy)
        hit = feedback in ("advanced", "cycled", "completed")
        if feedback in ("completed", "cycled"):
            if reporting:
                self.post(self.var_report, f"behavior-name={self.name},{feedback}")
            for f in self.cycle_flags:
                self.post_flag(f, True)
        next_ok = True
        if feedback == "completed":
            self.set_complete()
            self._markpt = None
            if self.perpetual:
                e.reset()
            next_ok = False
        self.nextpt = e.point
        post_wpt = (e.point != this_pt or (self.wptflag_on_start and not self._wpt_flag_published)
                    or self.completed or hit)
        if post_wpt:
            self._prevpt = this_pt
            for f in self.wpt_flags:
                self.post_flag(f, False)
            self._wpt_flag_published = True
        if e.cycles != self._prev_cycle:
            self.post(self.var_cyindex, float(e.cycles))
            self._prev_cycle = e.cycles
        if not next_ok:
            return None
        if e.index != self._prev_index:
            self.post(self.var_index, float(e.index))
            self._prev_index = e.index
        if reporting:
            dist = math.hypot(self.osx - self.nextpt[0], self.osy - self.nextpt[1])
            eta = dist / self.osv if self.osv > 0 else -1.0
            self.post(self.var_report, f"vname={self.bb.ownship},behavior-name={self.name},index={e.index},"
                      f"hits={e.capture_hits}/{e.total_hits},cycles={e.cycles},dist={dist:.0f},eta={eta:.0f}")
        self.trackpt = self.nextpt
        if lead_allowed and self.lead >= 0:
            anchor = None
            if e.index > 0:
                anchor = e.points[e.index - 1]
            elif e.cycles > 0:
                anchor = e.points[-1]
            elif self.lead_to_start:
                if self._markpt is None:
                    self._markpt = (self.osx, self.osy)
                anchor = self._markpt
            if anchor is not None:
                tx, ty = anchor
                nx, ny = self.nextpt
                qx, qy = perp_point_on_line(tx, ty, nx, ny, self.osx, self.osy)
                damper = 1.0
                if self.lead_damper > 0:
                    d_trk = math.hypot(qx - self.osx, qy - self.osy)
                    if d_trk < self.lead_damper:
                        damper += 2 * (1 - d_trk / self.lead_damper)
                ang = rel_bearing_deg(tx, ty, nx, ny)
                dist = min(math.hypot(nx - qx, ny - qy), self.lead * damper)
                self.trackpt = project(qx, qy, ang, dist)
        speed = self.cruise_speed()
        if self.slow_dist > 0:
            d_end = e.dist_to_end(self.osx, self.osy)
            if d_end <= self.stop_dist:
                speed = 0.0
            elif d_end < self.slow_dist:
                rng = self.slow_dist - self.stop_dist
                speed *= (d_end - self.stop_dist) / rng if rng > 0 else 0.0
        hdg = rel_bearing_deg(self.osx, self.osy, *self.trackpt)
        return course_speed_objective(self, hdg, speed, self.course_pct, self.speed_pct)

    def posted_vars(self) -> list[str]:
        out = super().posted_vars()
        for f in self.wpt_flags + self.cycle_flags:
            if f.var not in out:
                out.append(f.var)
        return out


BEHAVIORS = (Waypoint,)
