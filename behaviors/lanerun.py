"""BHV_LaneRun (ours; MOOS has none): a measurement lane held relative to the surveyed ship.

The ship's reported track is read from the blackboard (variable names with `ship_prefix`,
default SHIP):  SHIP_X, SHIP_Y (m, local x east / y north), SHIP_HEADING (deg), SHIP_SPEED
(m/s) and SHIP_TIME (helm seconds of that fix).  The ship is dead-reckoned from its last fix.

The lane: a straight line at compass `heading` (default the ship's heading) through the gate
G = (ship's reference point at `gate_time`) + `lane_offset` to starboard (ship-frame y, m)
+ `gate_along` ahead (ship-frame x, m).  The measured span runs `span = a:b` metres along the
lane from G (default -50:50).  Explicit `start = x,y` and `end = x,y` (and optional `gate =
x,y`, default mid-span) fix the lane in the local frame instead.

The paper asks each AUV to hold its path to +-1 m at beam depth +-1 m (Sec. II).
It steers onto the lane with `lead` look-ahead (Fig. 3's d_lookahead), holds `depth` (straight and level: narrow
heading and depth peaks), and sets its speed so it passes G at `gate_time`: the along-lane
distance left over the time left, clipped to [speed_min, speed_max] (nominal `speed` after the
gate or without a gate time).  It posts `gateflag`s when it passes G (with LANE_GATE_ERROR =
time late, s), LANE_STATUS each iteration, and completes (endflags) past the span's end.
"""

from __future__ import annotations

import math

from behaviors.behavior import Behavior, Flag, rel_bearing_deg
from behaviors.behavior import param_number as _num
from behaviors.geometry import parse_point
from behaviors.objective import Objective, zaic_peak


class LaneRun(Behavior):
    kind = "BHV_LaneRun"
    decides = ("heading", "speed", "depth")

    def __init__(self, name=None, **params):
        self.lane_offset = 0.0
        self.gate_along = 0.0
        self.heading: float | None = None
        self.span = (-50.0, 50.0)
        self.start: tuple[float, float] | None = None
        self.end: tuple[float, float] | None = None
        self.gate: tuple[float, float] | None = None
        self.gate_time: float | None = None
        self.speed = 1.5
        self.speed_min = 0.5
        self.speed_max = 2.5
        self.depth: float | None = None
        self.lead = 15.0
        self.ship_prefix = "SHIP"
        self.gate_flags: list[Flag] = []
        self._lane = None          # (gx, gy, ux, uy, s_start, s_end)
        self._gate_passed = False
        self.along_m = self.cross_m = 0.0
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "lane_offset":
            self.lane_offset = _num(v, None)
        elif param == "gate_along":
            self.gate_along = _num(v, None)
        elif param == "heading":
            self.heading = _num(v, None) % 360.0
        elif param == "span":
            a, _, b = v.partition(":")
            if not b:
                a, _, b = v.partition(",")
            self.span = (_num(a, None), _num(b, None))
            if self.span[1] <= self.span[0]:
                raise ValueError("span end must be beyond its start")
        elif param == "start":
            self.start = parse_point(v)
        elif param == "end":
            self.end = parse_point(v)
        elif param == "gate":
            self.gate = parse_point(v)
        elif param == "gate_time":
            self.gate_time = _num(v, None)
        elif param == "speed":
            self.speed = _num(v)
        elif param == "speed_min":
            self.speed_min = _num(v)
        elif param == "speed_max":
            self.speed_max = _num(v)
        elif param == "depth":
            self.depth = _num(v)
        elif param == "lead":
            self.lead = _num(v)
        elif param == "ship_prefix":
            self.ship_prefix = v
        elif param == "gateflag":
            self.gate_flags.append(Flag(v))
        else:
            return super().set_param(param, value)
        self._lane = None if param not in ("speed", "speed_min", "speed_max", "depth", "lead") else self._lane
        return True

    def macros(self) -> dict:
        return {"ALONG": self.along_m, "CROSS": self.cross_m}

    def info_vars(self):
        p = self.ship_prefix
        return super().info_vars() + [f"{p}_X", f"{p}_Y", f"{p}_HEADING", f"{p}_SPEED", f"{p}_TIME"]

    def _ship_lane(self):
        """The lane from the ship's latest report, or None when there is none."""
        bb, p = self.bb, self.ship_prefix
        x, y, h = bb.num(f"{p}_X"), bb.num(f"{p}_Y"), bb.num(f"{p}_HEADING")
        if x is None or y is None or h is None:
            return None
        v = bb.num(f"{p}_SPEED", 0.0)
        t0 = bb.num(f"{p}_TIME", bb.post_time(f"{p}_X"))
        t_ref = self.gate_time if self.gate_time is not None else self.time_s
        hr = math.radians(h)
        fx, fy = math.sin(hr), math.cos(hr)          # ship's bow direction (east, north)
        sx, sy = fy, -fx                             # starboard (ship-frame +y)
        dt = t_ref - t0
        gx = x + v * dt * fx + self.lane_offset * sx + self.gate_along * fx
        gy = y + v * dt * fy + self.lane_offset * sy + self.gate_along * fy
        lh = math.radians(self.heading if self.heading is not None else h)
        return gx, gy, math.sin(lh), math.cos(lh), self.span[0], self.span[1]

    def _fixed_lane(self):
        (ax, ay), (bx, by) = self.start, self.end
        L = math.hypot(bx - ax, by - ay)
        if L <= 0:
            raise ValueError("start and end are the same point")
        ux, uy = (bx - ax) / L, (by - ay) / L
        gx, gy = self.gate if self.gate else ((ax + bx) / 2, (ay + by) / 2)
        s0 = (ax - gx) * ux + (ay - gy) * uy
        s1 = (bx - gx) * ux + (by - gy) * uy
        return gx, gy, ux, uy, s0, s1

    def lane(self):
        if self.start is not None and self.end is not None:
            return self._fixed_lane()
        lane = self._ship_lane()
        return lane if lane is not None else self._lane

    def on_run_state(self):
        if not self.update_platform():
            return None
        lane = self.lane()
        if lane is None:
            self.post_warning(f"no ship track ({self.ship_prefix}_X/_Y/_HEADING) and no start/end")
            return None
        self._lane = lane
        gx, gy, ux, uy, s0, s1 = lane
        rx, ry = self.osx - gx, self.osy - gy
        s = rx * ux + ry * uy
        e = rx * uy - ry * ux                       # + to the right of the lane direction
        self.along_m, self.cross_m = s, e
        if s >= 0 and not self._gate_passed:
            self._gate_passed = True
            late = (self.time_s - self.gate_time) if self.gate_time is not None else 0.0
            self.post("LANE_GATE_ERROR", late, True)
            for f in self.gate_flags:
                self.post_flag(f)
        if s >= s1:
            self.set_complete()
            return None
        lane_hdg = math.degrees(math.atan2(ux, uy)) % 360.0
        # aim at a point `lead` ahead of the perpendicular foot on the lane
        ax, ay = gx + ux * (s + self.lead), gy + uy * (s + self.lead)
        hdg = rel_bearing_deg(self.osx, self.osy, ax, ay)
        speed = self.speed
        if self.gate_time is not None and s < 0:
            t_left = self.gate_time - self.time_s
            if t_left <= 0:
                speed = self.speed_max
            else:
                err = math.radians(abs((hdg - lane_hdg + 180) % 360 - 180))
                speed = (-s / t_left) / max(0.5, math.cos(err))
        speed = min(self.speed_max, max(self.speed_min, speed))
        self.post("LANE_STATUS", f"name={self.name},along={s:.1f},cross={e:.1f},speed={speed:.2f}")
        dom = self.domain
        obj = Objective(pwt=self.pwt,
                        heading=zaic_peak(dom.heading_deg, hdg, 2.0, 60.0, 10.0, wrap=360.0),
                        speed=zaic_peak(dom.speed_mps, speed, 0.0, 0.5))
        if self.depth is not None:
            obj.depth = zaic_peak(dom.depth_m, self.depth, 0.5, 20.0, 20.0)
        return obj


BEHAVIORS = (LaneRun,)
