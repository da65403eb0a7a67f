"""The shape BHV_ConstantDepth, BHV_ConstantHeading and BHV_ConstantSpeed share in MOOS: a ZAIC
peak at a set value of one decision variable, with `peakwidth`, `basewidth`, `summitdelta` and
a `<target>_mismatch_var` that reports how far the vehicle is from the set value."""

from __future__ import annotations

from behaviors.behavior import Behavior
from behaviors.behavior import param_number as _num


class ConstantPeak(Behavior):
    target = ""                        # the parameter and decision variable: depth, heading, speed
    nav_var = ""                       # the blackboard variable holding the vehicle's own value
    peak_defaults = (0.0, 0.0, 0.0)    # MOOS's peakwidth, basewidth, summitdelta for this behaviour
    default_duration = 0.0

    def __init__(self, name=None, **params):
        setattr(self, self.target, 0.0)
        self.peakwidth, self.basewidth, self.summitdelta = self.peak_defaults
        setattr(self, f"{self.target}_mismatch_var", "")
        super().__init__(name, **params)

    def parse_target(self, text: str) -> float:
        return _num(text)

    def set_param(self, param, value):
        v = value.strip()
        if param == self.target:
            setattr(self, self.target, self.parse_target(v))
        elif param == "peakwidth":
            self.peakwidth = _num(v)
        elif param == "basewidth":
            self.basewidth = _num(v)
        elif param == "summitdelta":
            self.summitdelta = min(100.0, _num(v))
        elif param == f"{self.target}_mismatch_var":
            setattr(self, param, v)
        else:
            return super().set_param(param, value)
        return True

    def mismatch(self) -> float:
        return abs(getattr(self, self.target) - self.bb.num(self.nav_var, 0.0))

    def report_mismatch(self, delta: float) -> None:
        var = getattr(self, f"{self.target}_mismatch_var")
        if var:
            self.post(var, delta)
