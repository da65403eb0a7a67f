"""BHV_Rendezvous (ours): be at `point` at `arrival_time` (helm seconds), never stopping.

It heads straight for the point at the speed that arrives on time (distance / time left,
clipped to [speed_min, speed_max]).  When even speed_min would be early it absorbs the slack by
orbiting the point at `loiter_radius` at speed_min (a torpedo vehicle cannot hover), and
leaves the orbit when the straight run at speed_min takes the time left.  It completes
(endflags; RENDEZVOUS_ERROR = seconds late) inside `capture_radius` once within
`time_tolerance` of the arrival time, or at any time after it.
"""

from __future__ import annotations

import math

from behaviors.behavior import Behavior, parse_bool, rel_bearing_deg
from behaviors.behavior import param_number as _num
from behaviors.geometry import parse_point
from behaviors.objective import zaic_peak
from behaviors.waypoint import course_speed_objective


class Rendezvous(Behavior):
    kind = "BHV_Rendezvous"
    decides = ("heading", "speed")

    def __init__(self, name=None, **params):
        self.point: tuple[float, float] | None = None
        self.arrival_time = 0.0
        self.speed_min = 0.5
        self.speed_max = 2.0
        self.capture_radius = 5.0
        self.loiter_radius = 25.0
        self.time_tolerance = 10.0
        self.clockwise = True
        self.depth: float | None = None
        self.mode = "transit"
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "point":
            self.point = parse_point(v)
        elif param in ("arrival_time", "time"):
            self.arrival_time = _num(v, None)
        elif param == "speed_min":
            self.speed_min = _num(v)
        elif param in ("speed_max", "speed"):
            self.speed_max = _num(v)
        elif param == "capture_radius":
            self.capture_radius = _num(v)
        elif param == "loiter_radius":
            self.loiter_radius = _num(v)
        elif param == "time_tolerance":
            self.time_tolerance = _num(v)
        elif param == "clockwise":
            b = parse_bool(v)
            if b is None:
                return False
            self.clockwise = b
        elif param == "depth":
            self.depth = _num(v)
        else:
            return super().set_param(param, value)
        return True

    def on_run_state(self):
        if self.point is None or not self.update_platform():
            return None
        px, py = self.point
        d = math.hypot(px - self.osx, py - self.osy)
        t_left = self.arrival_time - self.time_s
        if d <= self.capture_radius and t_left <= self.time_tolerance:
            self.post("RENDEZVOUS_ERROR", -t_left, True)
            self.set_complete()
            return None
        if t_left <= 0:
            self.mode, hdg, speed = "late", rel_bearing_deg(self.osx, self.osy, px, py), self.speed_max
        else:
            need = d / t_left
            if need >= self.speed_min or d > self.loiter_radius * 1.5:
                self.mode = "transit"
                hdg = rel_bearing_deg(self.osx, self.osy, px, py)
                speed = min(self.speed_max, max(self.speed_min, need))
            else:
                self.mode = "loiter"
                r = self.loiter_radius
                radial = rel_bearing_deg(px, py, self.osx, self.osy)
                ahead = math.degrees(min(1.0, 10.0 / max(r, 1.0)))
                ang = radial + (ahead if self.clockwise else -ahead)
                tx = px + r * math.sin(math.radians(ang))
                ty = py + r * math.cos(math.radians(ang))
                hdg = rel_bearing_deg(self.osx, self.osy, tx, ty)
                speed = self.speed_min
        obj = course_speed_objective(self, hdg, speed)
        if self.depth is not None:
            obj.depth = zaic_peak(self.domain.depth_m, self.depth, 0.5, 20.0, 20.0)
        return obj


BEHAVIORS = (Rendezvous,)
