"""BHV_CalibrationCircle (ours): the paper's magnetometer calibration manoeuvre.

A full heading circle (`turns` x 360 degrees, plus `extra_deg`) at `depth`, `radius` metres
about `center` (default: where the vehicle is when the behaviour starts running), at `speed`,
`clockwise` or, by default, counter-clockwise as in the paper's calibration run (Sec. IV: a
circular path for a 360 deg heading change while pitching and rolling as in an operational turn).  It steers to a point `lead` metres of arc ahead on the circle, so it joins
the circle from anywhere; heading turned is counted from NAV_HEADING once the vehicle is within
`tolerance` of the radius.  Posts CALIBRATION_TURNED_DEG; completes (endflags) when done.
"""

from __future__ import annotations

import math

from behaviors.behavior import Behavior, parse_bool, rel_bearing_deg
from behaviors.behavior import param_number as _num
from behaviors.geometry import parse_point
from behaviors.objective import Objective, zaic_peak


class CalibrationCircle(Behavior):
    kind = "BHV_CalibrationCircle"
    decides = ("heading", "speed", "depth")

    def __init__(self, name=None, **params):
        self.center: tuple[float, float] | None = None
        self.radius = 20.0
        self.speed = 1.0
        self.depth: float | None = None
        self.turns = 1.0
        self.extra_deg = 0.0
        self.clockwise = False     # the paper's calibration run circled counter-clockwise
        self.lead = 10.0
        self.tolerance = 5.0
        self.turned_deg = 0.0
        self._last_h: float | None = None
        self._on_circle = False
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "center":
            self.center = None if v.lower() == "present_position" else parse_point(v)
        elif param == "radius":
            self.radius = max(1.0, _num(v))
        elif param == "speed":
            self.speed = _num(v)
        elif param == "depth":
            self.depth = _num(v)
        elif param == "turns":
            self.turns = _num(v)
        elif param == "extra_deg":
            self.extra_deg = _num(v)
        elif param == "clockwise":
            b = parse_bool(v)
            if b is None:
                return False
            self.clockwise = b
        elif param == "lead":
            self.lead = _num(v)
        elif param == "tolerance":
            self.tolerance = _num(v)
        else:
            return super().set_param(param, value)
        return True

    def on_run_state(self):
        if not self.update_platform():
            return None
        if self.center is None:
            self.center = (self.osx, self.osy)
        cx, cy = self.center
        d = math.hypot(self.osx - cx, self.osy - cy)
        if not self._on_circle and abs(d - self.radius) <= self.tolerance:
            self._on_circle = True
            self._last_h = self.osh
        if self._on_circle:
            dh = (self.osh - self._last_h + 180.0) % 360.0 - 180.0
            self.turned_deg += dh if self.clockwise else -dh
            self._last_h = self.osh
            self.post("CALIBRATION_TURNED_DEG", max(0.0, self.turned_deg))
            if self.turned_deg >= 360.0 * self.turns + self.extra_deg:
                self.set_complete()
                return None
        radial = rel_bearing_deg(cx, cy, self.osx, self.osy) if d > 1e-6 else self.osh
        ahead = math.degrees(min(1.2, self.lead / self.radius))
        ang = math.radians(radial + (ahead if self.clockwise else -ahead))
        tx, ty = cx + self.radius * math.sin(ang), cy + self.radius * math.cos(ang)
        hdg = rel_bearing_deg(self.osx, self.osy, tx, ty)
        dom = self.domain
        obj = Objective(pwt=self.pwt,
                        heading=zaic_peak(dom.heading_deg, hdg, 0.0, 90.0, 0.0, wrap=360.0),
                        speed=zaic_peak(dom.speed_mps, self.speed, 0.0, 0.5))
        if self.depth is not None:
            obj.depth = zaic_peak(dom.depth_m, self.depth, 0.5, 20.0, 20.0)
        return obj


BEHAVIORS = (CalibrationCircle,)
