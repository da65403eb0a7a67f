"""BHV_ConstantHeading and BHV_ConstantSpeed (MOOS semantics, default duration 0 as in MOOS)."""

from __future__ import annotations

from behaviors.behavior import param_number as _num
from behaviors.constant import ConstantPeak
from behaviors.objective import Objective, zaic_peak


class ConstantHeading(ConstantPeak):
    kind = "BHV_ConstantHeading"
    decides = ("heading",)
    target, nav_var = "heading", "NAV_HEADING"
    peak_defaults = (10.0, 170.0, 25.0)

    def __init__(self, name=None, **params):
        self.complete_thresh = -1.0
        super().__init__(name, **params)

    def parse_target(self, text: str) -> float:
        return _num(text, None) % 360.0

    def set_param(self, param, value):
        if param == "complete_thresh":
            self.complete_thresh = _num(value.strip(), None)
            return True
        return super().set_param(param, value)

    def on_run_state(self):
        osh = self.bb.num("NAV_HEADING", 0.0) % 360.0
        delta = abs((self.heading - osh + 180.0) % 360.0 - 180.0)
        self.report_mismatch(delta)
        if delta < self.complete_thresh:
            self.set_complete()
            return None
        return Objective(pwt=self.pwt, heading=zaic_peak(self.domain.heading_deg, self.heading, self.peakwidth,
                                                         self.basewidth, self.summitdelta, wrap=360.0))


class ConstantSpeed(ConstantPeak):
    kind = "BHV_ConstantSpeed"
    decides = ("speed",)
    target, nav_var = "speed", "NAV_SPEED"
    peak_defaults = (0.0, 0.2, 0.0)

    def on_run_state(self):
        self.report_mismatch(self.mismatch())
        return Objective(pwt=self.pwt, speed=zaic_peak(self.domain.speed_mps, self.speed, self.peakwidth,
                                                       self.basewidth, self.summitdelta))


BEHAVIORS = (ConstantHeading, ConstantSpeed)
