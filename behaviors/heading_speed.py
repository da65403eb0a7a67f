"""BHV_ConstantHeading and BHV_ConstantSpeed (MOOS semantics, default duration 0 as in MOOS)."""

from __future__ import annotations

from behaviors.behavior import Behavior
from behaviors.behavior import param_number as _num
from behaviors.objective import Objective, zaic_peak


class ConstantHeading(Behavior):
    kind = "BHV_ConstantHeading"
    decides = ("heading",)
    default_duration = 0.0

    def __init__(self, name=None, **params):
        self.heading = 0.0
        self.peakwidth = 10.0
        self.basewidth = 170.0
        self.summitdelta = 25.0
        self.complete_thresh = -1.0
        self.heading_mismatch_var = ""
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "heading":
            self.heading = _num(v, None) % 360.0
        elif param == "peakwidth":
            self.peakwidth = _num(v)
        elif param == "basewidth":
            self.basewidth = _num(v)
        elif param == "summitdelta":
            self.summitdelta = min(100.0, _num(v))
        elif param == "complete_thresh":
            self.complete_thresh = _num(v, None)
        elif param == "heading_mismatch_var":
            self.heading_mismatch_var = v
        else:
            return super().set_param(param, value)
        return True

    def on_run_state(self):
        osh = self.bb.num("NAV_HEADING", 0.0) % 360.0
        delta = abs((self.heading - osh + 180.0) % 360.0 - 180.0)
        if self.heading_mismatch_var:
            self.post(self.heading_mismatch_var, delta)
        if delta < self.complete_thresh:
            self.set_complete()
            return None
        return Objective(pwt=self.pwt, heading=zaic_peak(self.domain.heading_deg, self.heading, self.peakwidth,
                                                         self.basewidth, self.summitdelta, wrap=360.0))


class ConstantSpeed(Behavior):
    kind = "BHV_ConstantSpeed"
    decides = ("speed",)
    default_duration = 0.0

    def __init__(self, name=None, **params):
        self.speed = 0.0
        self.peakwidth = 0.0
        self.basewidth = 0.2
        self.summitdelta = 0.0
        self.speed_mismatch_var = ""
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "speed":
            self.speed = _num(v)
        elif param == "peakwidth":
            self.peakwidth = _num(v)
        elif param == "basewidth":
            self.basewidth = _num(v)
        elif param == "summitdelta":
            self.summitdelta = min(100.0, _num(v))
        elif param == "speed_mismatch_var":
            self.speed_mismatch_var = v
        else:
            return super().set_param(param, value)
        return True

    def on_run_state(self):
        if self.speed_mismatch_var:
            self.post(self.speed_mismatch_var, abs(self.speed - self.bb.num("NAV_SPEED", 0.0)))
        return Objective(pwt=self.pwt, speed=zaic_peak(self.domain.speed_mps, self.speed, self.peakwidth,
                                                       self.basewidth, self.summitdelta))


BEHAVIORS = (ConstantHeading, ConstantSpeed)
