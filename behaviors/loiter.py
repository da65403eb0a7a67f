"""BHV_Loiter (circulate a polygon's vertices forever) and BHV_StationKeep.

Loiter visits the polygon's vertices in turn, `clockwise = true|false|best`, with the Waypoint
arrival rules (`capture_radius`/`radius`, `slip_radius`/`nm_radius`) and lead steering along
each edge.  `center_assign = x,y` (or `present_position`) moves the polygon; `acquire_dist` is
the distance beyond which it is "acquiring" (it heads to the nearest vertex first).

StationKeep: MOOS's rules (full `transit_speed` beyond `outer_radius`, `outer_speed` ramping
down to zero at `inner_radius`, drift inside).  A torpedo vehicle cannot hover, so
`min_speed > 0` (ours) replaces the drift with an orbit of the station at radius
(inner+outer)/2 at that speed.
"""

from __future__ import annotations

import math

from behaviors.behavior import Behavior, parse_bool, rel_bearing_deg
from behaviors.behavior import param_number as _num
from behaviors.geometry import Polygon, parse_point, parse_points
from behaviors.objective import Objective, zaic_peak
from behaviors.waypoint import WaypointEngine, _normalize, course_speed_objective


class Loiter(Behavior):
    kind = "BHV_Loiter"
    decides = ("heading", "speed")

    def __init__(self, name=None, **params):
        self.engine = WaypointEngine()
        self.engine.repeats = -1
        self.engine.capture_radius = 3.0
        self.engine.slip_radius = 15.0
        self.polygon: Polygon | None = None
        self._poly_pts: list[tuple[float, float]] = []
        self.clockwise = "true"
        self.speed = 0.0
        self.speed_alt = -1.0
        self.use_alt_speed = False
        self.acquire_dist = 10.0
        self.center_activate = False
        self._center_pending = False
        self._acquiring = True
        self._order_set = False
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "polygon":
            self._poly_pts = parse_points(v)
            self.polygon = Polygon(self._poly_pts)
            self._order_set = False
        elif param in ("center_assign", "xcenter_assign", "ycenter_assign"):
            if v.lower() == "present_position":
                self._center_pending = True
            else:
                self._move_center(*parse_point(v) if param == "center_assign" else self._axis(param, v))
        elif param == "center_activate":
            b = parse_bool(v)
            if b is None:
                return False
            self.center_activate = b
        elif param == "clockwise":
            if v.lower() not in ("true", "false", "best"):
                return False
            self.clockwise = v.lower()
            self._order_set = False
        elif param == "speed":
            self.speed = _num(v)
        elif param == "speed_alt":
            self.speed_alt = _num(v)
        elif param == "use_alt_speed":
            b = parse_bool(v)
            if b is None:
                return False
            self.use_alt_speed = b
        elif param in ("radius", "capture_radius"):
            self.engine.capture_radius = _num(v)
        elif param in ("nm_radius", "slip_radius"):
            self.engine.slip_radius = _num(v)
        elif param in ("acquire_dist", "acquire_distance"):
            self.acquire_dist = _num(v)
        elif param in ("patience", "slingshot", "spiral_factor", "mod_poly_rad"):
            pass
        else:
            return super().set_param(param, value)
        return True

    def _axis(self, param, v):
        cx, cy = self.polygon.centroid() if self.polygon else (0.0, 0.0)
        return (_num(v, None), cy) if param == "xcenter_assign" else (cx, _num(v, None))

    def _move_center(self, x, y):
        if not self._poly_pts:
            return
        cx, cy = Polygon(self._poly_pts).centroid()
        self._poly_pts = [(px - cx + x, py - cy + y) for px, py in self._poly_pts]
        self.polygon = Polygon(self._poly_pts)
        self._order_set = False

    def on_idle_to_run_state(self):
        if self.center_activate:
            self._center_pending = True

    def _set_order(self):
        pts = list(self._poly_pts)
        cw_file = self.polygon.is_clockwise()
        want_cw = True
        if self.clockwise == "false":
            want_cw = False
        elif self.clockwise == "best":
            # the direction that turns the vehicle least onto the nearest edge
            cx, cy = self.polygon.centroid()
            brg = rel_bearing_deg(cx, cy, self.osx, self.osy)
            cw_heading = (brg + 90.0) % 360.0
            want_cw = abs((cw_heading - self.osh + 180) % 360 - 180) <= 90
        if want_cw != cw_file:
            pts.reverse()
        # start at the nearest vertex
        i0 = min(range(len(pts)), key=lambda i: math.hypot(pts[i][0] - self.osx, pts[i][1] - self.osy))
        pts = pts[i0:] + pts[:i0]
        self.engine.set_points(pts)
        self.engine.repeats = -1
        self._order_set = True

    def on_run_state(self):
        if not self._poly_pts:
            return None
        if not self.update_platform():
            return None
        if self._center_pending:
            self._move_center(self.osx, self.osy)
            self._center_pending = False
        if not self._order_set:
            self._set_order()
        e = self.engine
        inside = self.polygon.contains(self.osx, self.osy) or self.polygon.dist_to_edge(self.osx, self.osy) < self.acquire_dist
        if self._acquiring and inside:
            self._acquiring = False
        prev = e.points[e.index - 1]
        e.prev_point = prev
        e.step(self.osx, self.osy)
        nx, ny = e.point
        ax, ay = e.points[e.index - 1]
        tx, ty = nx, ny
        if not self._acquiring:
            from behaviors.geometry import perp_point_on_line, project
            qx, qy = perp_point_on_line(ax, ay, nx, ny, self.osx, self.osy)
            lead = min(math.hypot(nx - qx, ny - qy), max(5.0, e.capture_radius * 2))
            tx, ty = project(qx, qy, rel_bearing_deg(ax, ay, nx, ny), lead)
        self.post("LOITER_INDEX", float(e.index))
        self.post("LOITER_ACQUIRE", "true" if self._acquiring else "false")
        speed = self.speed_alt if (self.use_alt_speed and self.speed_alt >= 0) else self.speed
        return course_speed_objective(self, rel_bearing_deg(self.osx, self.osy, tx, ty), speed)


class StationKeep(Behavior):
    kind = "BHV_StationKeep"
    decides = ("heading", "speed")

    def __init__(self, name=None, **params):
        self.station: tuple[float, float] | None = None
        self.center_activate = False
        self.inner_radius = 4.0
        self.outer_radius = 15.0
        self.outer_speed = 1.2
        self.transit_speed = 2.5
        self.swing_time = 0.0
        self.hibernation_radius = -1.0
        self.min_speed = 0.0
        self._pending_center = False
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param in ("station_pt", "point"):
            if v.lower() == "present_position":
                self._pending_center = True
            else:
                self.station = parse_point(v)
        elif param == "center_activate":
            b = parse_bool(v)
            if b is None:
                return False
            self.center_activate = b
        elif param == "inner_radius":
            self.inner_radius = _num(v)
        elif param == "outer_radius":
            self.outer_radius = _num(v)
        elif param == "outer_speed":
            self.outer_speed = _num(v)
        elif param in ("transit_speed", "extra_speed"):
            self.transit_speed = _num(v)
        elif param == "swing_time":
            self.swing_time = _num(v)
        elif param == "hibernation_radius":
            self.hibernation_radius = _num(v, None)
        elif param == "min_speed":
            self.min_speed = _num(v)
        else:
            return super().set_param(param, value)
        return True

    def on_idle_to_run_state(self):
        if self.center_activate:
            self._pending_center = True

    def on_run_state(self):
        if not self.update_platform():
            return None
        if self._pending_center or (self.station is None and self.center_activate):
            self.station = (self.osx, self.osy)
            self._pending_center = False
        if self.station is None:
            self.station = (self.osx, self.osy) if self.center_activate else None
            if self.station is None:
                return None
        sx, sy = self.station
        d = math.hypot(self.osx - sx, self.osy - sy)
        self.post("PSKEEP_MODE", "SEEKING_STATION" if d > self.outer_radius else "AT_STATION")
        self.post("DIST_TO_STATION", d)
        brg = rel_bearing_deg(self.osx, self.osy, sx, sy)
        if self.min_speed > 0 and d <= self.outer_radius:
            r = 0.5 * (self.inner_radius + self.outer_radius)
            radial = rel_bearing_deg(sx, sy, self.osx, self.osy)
            # tangent (clockwise) plus a correction toward the orbit radius
            corr = max(-60.0, min(60.0, 45.0 * (d - r) / max(r, 1.0)))
            hdg = (radial + 90.0 + corr) % 360.0
            return course_speed_objective(self, hdg, self.min_speed)
        if d > self.outer_radius:
            speed = self.transit_speed
        elif d > self.inner_radius:
            speed = self.outer_speed * (d - self.inner_radius) / max(1e-9, self.outer_radius - self.inner_radius)
        else:
            speed = 0.0
        dom = self.domain
        crs = zaic_peak(dom.heading_deg, brg, 0.0, 180.0, 50.0, 0.0, 100.0, wrap=360.0)
        spd = zaic_peak(dom.speed_mps, speed, 0.1, 2.0, 20.0, 0.0, 100.0)
        return Objective(pwt=self.pwt, heading=_normalize(crs, 50.0), speed=_normalize(spd, 50.0))


BEHAVIORS = (Loiter, StationKeep)
