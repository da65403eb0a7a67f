"""BHV_PeriodicSurface: come up for a GPS fix every `period` seconds (MOOS semantics).

The period restarts whenever `mark_variable` (default GPS_UPDATE_RECEIVED) is posted; when it
runs out the behaviour asks for depth 0 at `ascent_speed` with its (normally high) pwt, posts
`pending_status_var` (PENDING_SURFACE, seconds until surfacing) and, once shallower than
`zero_speed_depth`, asks for zero speed and counts `atsurface_status_var` (TIME_AT_SURFACE)
until a fix arrives or `max_time_at_surface` passes.
"""

from __future__ import annotations


from behaviors.behavior import Behavior
from behaviors.behavior import param_number as _num
from behaviors.objective import Objective, zaic_peak


class PeriodicSurface(Behavior):
    kind = "BHV_PeriodicSurface"
    decides = ("depth", "speed")

    def __init__(self, name=None, **params):
        self.period = 300.0
        self.mark_variable = "GPS_UPDATE_RECEIVED"
        self.pending_var = "PENDING_SURFACE"
        self.atsurface_var = "TIME_AT_SURFACE"
        self.ascent_speed = -1.0
        self.zero_speed_depth = 0.0
        self.max_time_at_surface = 300.0
        self.ascent_grade = "linear"
        self._mark_time: float | None = None
        self._mark_seen: float | None = None
        self._surface_arrival: float | None = None
        self.state_name = "waiting"
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "period":
            self.period = _num(v)
        elif param in ("mark_variable", "acomms_mark_variable"):
            self.mark_variable = v
        elif param in ("pending_status_variable", "pending_status_var"):
            self.pending_var = v
        elif param in ("atsurface_status_variable", "atsurface_status_var"):
            self.atsurface_var = v
        elif param in ("ascent_speed", "speed_to_surface"):
            self.ascent_speed = _num(v)
        elif param == "zero_speed_depth":
            self.zero_speed_depth = _num(v)
        elif param == "max_time_at_surface":
            self.max_time_at_surface = _num(v)
        elif param == "ascent_grade":
            if v.lower() not in ("linear", "quadratic", "quasi", "fullspeed", "full_speed"):
                return False
            self.ascent_grade = v.lower()
        else:
            return super().set_param(param, value)
        return True

    def _check_mark(self) -> None:
        t = self.bb.post_time(self.mark_variable) if self.bb.has(self.mark_variable) else None
        if t is not None and t != self._mark_seen:
            self._mark_seen = t
            self._mark_time = self.time_s
            self._surface_arrival = None
            self.state_name = "waiting"

    def on_idle_state(self):
        if self._mark_time is None:
            self._mark_time = self.time_s
        self._check_mark()

    def on_run_state(self):
        if self._mark_time is None:
            self._mark_time = self.time_s
        self._check_mark()
        depth = self.bb.num("NAV_DEPTH", 0.0)
        speed_now = self.bb.num("NAV_SPEED", 0.0)
        pending = self.period - (self.time_s - self._mark_time)
        self.post(self.pending_var, max(0.0, pending))
        if pending > 0:
            self.state_name = "waiting"
            return None
        dom = self.domain
        if depth > self.zero_speed_depth and self._surface_arrival is None:
            self.state_name = "surfacing"
            asc = self.ascent_speed if self.ascent_speed >= 0 else max(speed_now, 0.5)
            return Objective(pwt=self.pwt, depth=zaic_peak(dom.depth_m, 0.0, 0.0, 100.0),
                             speed=zaic_peak(dom.speed_mps, asc, 0.1, 1.0))
        if self._surface_arrival is None:
            self._surface_arrival = self.time_s
        self.state_name = "at_surface"
        at = self.time_s - self._surface_arrival
        self.post(self.atsurface_var, at)
        if at >= self.max_time_at_surface:
            self._mark_time = self.time_s
            self._surface_arrival = None
            self.state_name = "waiting"
            return None
        return Objective(pwt=self.pwt, depth=zaic_peak(dom.depth_m, 0.0, 0.0, 100.0),
                         speed=zaic_peak(dom.speed_mps, 0.0, 0.0, 0.5))


BEHAVIORS = (PeriodicSurface,)
