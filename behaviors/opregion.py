"""BHV_OpRegion: a safety envelope (polygon, max depth, max time, min altitude).

No objective.  On a breach it posts the matching `breached_*_flag`s and a BHV_ERROR, which makes
the helm all-stop (IVPHELM_ALLSTOP = BehaviorError), as in MOOS.  `soft_poly_breach = true`
posts a warning instead.  `trigger_entry_time` / `trigger_exit_time` debounce the polygon test.
"""

from __future__ import annotations

from behaviors.behavior import Behavior, Flag, parse_bool
from behaviors.behavior import param_number as _num
from behaviors.geometry import Polygon, parse_points


class OpRegion(Behavior):
    kind = "BHV_OpRegion"

    def __init__(self, name=None, **params):
        self.polygons: list[Polygon] = []
        self.max_depth = 0.0
        self.min_altitude = 0.0
        self.max_time = 0.0
        self.trigger_entry_time = 1.0
        self.trigger_exit_time = 0.5
        self.trigger_on_entry = False
        self.soft_poly_breach = False
        self.reset_var = ""
        self.time_remaining_var = ""
        self.breach_flags = {"poly": [], "time": [], "depth": [], "altitude": []}
        self._elapsed = 0.0
        self._prev_time: float | None = None
        self._in_poly = False
        self._secs_in = self._secs_out = 0.0
        self._entry_made = False
        self._poly_flags_posted = False
        self.breach: str = ""
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "polygon":
            self.polygons.append(Polygon(parse_points(v)))
        elif param == "max_depth":
            self.max_depth = _num(v)
        elif param == "min_altitude":
            self.min_altitude = _num(v)
        elif param == "max_time":
            self.max_time = _num(v)
        elif param == "trigger_entry_time":
            self.trigger_entry_time = _num(v)
            self.trigger_on_entry = self.trigger_entry_time > 0
        elif param == "trigger_exit_time":
            self.trigger_exit_time = _num(v)
        elif param == "soft_poly_breach":
            b = parse_bool(v)
            if b is None:
                return False
            self.soft_poly_breach = b
        elif param == "reset_var":
            self.reset_var = v
        elif param == "time_remaining_var":
            self.time_remaining_var = v
        elif param in ("breached_poly_flag", "breached_time_flag", "breached_depth_flag",
                       "breached_altitude_flag"):
            self.breach_flags[param.split("_")[1]].append(Flag(v))
        elif param == "opregion_poly_var":
            pass
        else:
            return super().set_param(param, value)
        return True

    def info_vars(self):
        out = super().info_vars()
        if self.reset_var:
            out.append(self.reset_var)
        return out

    def _breach(self, what: str, msg: str) -> None:
        for f in self.breach_flags[what]:
            self.post_flag(f)
        self.breach = what
        self.post_error(msg)

    def on_run_state(self):
        now = self.time_s
        dt = 0.0 if self._prev_time is None else max(0.0, now - self._prev_time)
        self._prev_time = now
        self._elapsed += dt
        if self.reset_var and self.bb.text(self.reset_var).lower() == "true":
            self._elapsed = 0.0
            self.post(self.reset_var, "false")
        if self.time_remaining_var and self.max_time > 0:
            self.post(self.time_remaining_var, max(0.0, self.max_time - self._elapsed))
        self._poly_verify(dt)
        if self.max_depth > 0:
            d = self.bb.num("NAV_DEPTH")
            if d is None:
                self.post_error("No ownship depth in info_buffer.")
            elif d > self.max_depth:
                self._breach("depth", f"OpRegion Depth failure: max:{self.max_depth:g} detected:{d:.2f}")
        if self.min_altitude > 0:
            a = self.bb.num("NAV_ALTITUDE")
            if a is not None and a < self.min_altitude:
                self._breach("altitude", f"OpRegion Altitude failure: min:{self.min_altitude:g} detected:{a:.2f}")
        if self.max_time > 0 and self._elapsed > self.max_time:
            self._breach("time", f"OpRegion timeout failure: MaxTime:{self.max_time:g} Elapsed Time: {self._elapsed:.1f}")
        return None

    def _poly_verify(self, dt: float) -> None:
        if not self.polygons:
            return
        x, y = self.bb.num("NAV_X"), self.bb.num("NAV_Y")
        if x is None or y is None:
            self.post_error("No ownship info in info_buffer")
            return
        inside = True
        for p in self.polygons:           # all(...), without a generator per iteration
            if not p.contains(x, y):
                inside = False
                break
        if inside:
            self._secs_out = 0.0
            self._secs_in = self._secs_in + dt if self._in_poly else 0.0
            self._in_poly = True
            if self._secs_in >= self.trigger_entry_time:
                self._entry_made = True
            return
        self._secs_in = 0.0
        self._secs_out = self._secs_out + dt if not self._in_poly else 0.0
        self._in_poly = False
        if self.trigger_on_entry and not self._entry_made:
            return
        if self._secs_out < self.trigger_exit_time:
            return
        if not self._poly_flags_posted:
            for f in self.breach_flags["poly"]:
                self.post_flag(f)
            self._poly_flags_posted = True
        self.breach = "poly"
        if self.soft_poly_breach:
            self.post_warning("Soft polygon containment breach")
            self._poly_flags_posted = False
            self._entry_made = False
        else:
            self.post_error(f"BHV_OpRegion Polygon containment failure:  x={x:.1f} y={y:.1f}")


BEHAVIORS = (OpRegion,)
