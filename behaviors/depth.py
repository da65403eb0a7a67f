"""Depth behaviours: BHV_ConstantDepth, BHV_MaxDepth, BHV_GoToDepth (MOOS semantics).

As in MOOS, ConstantDepth (like ConstantHeading/Speed) has a default `duration` of 0, so a file
must say `duration = no-time-limit` (or a time) for it to last beyond its first iteration.
"""

from __future__ import annotations

from behaviors.behavior import Behavior, param_number
from behaviors.constant import ConstantPeak
from behaviors.objective import Objective, zaic_leq, zaic_peak


_num = param_number


class ConstantDepth(ConstantPeak):
    kind = "BHV_ConstantDepth"
    decides = ("depth",)
    target, nav_var = "depth", "NAV_DEPTH"
    peak_defaults = (3.0, 100.0, 50.0)

    def on_run_state(self):
        self.osd = self.bb.num("NAV_DEPTH", 0.0)
        if self.depth_mismatch_var:        # (the mismatch is only wanted to be reported)
            self.report_mismatch(self.mismatch())
        return Objective(pwt=self.pwt, depth=zaic_peak(self.domain.depth_m, self.depth, self.peakwidth,
                                                       self.basewidth, self.summitdelta))


class MaxDepth(Behavior):
    kind = "BHV_MaxDepth"
    decides = ("depth",)

    def __init__(self, name=None, **params):
        self.max_depth = 0.0
        self.basewidth = 100.0
        self.depth_slack_var = ""
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "max_depth":
            self.max_depth = _num(v)
        elif param in ("basewidth", "tolerance"):
            self.basewidth = _num(v)
        elif param == "depth_slack_var":
            self.depth_slack_var = v
        else:
            return super().set_param(param, value)
        return True

    def on_run_state(self):
        self.osd = self.bb.num("NAV_DEPTH", 0.0)
        if self.depth_slack_var:
            self.post(self.depth_slack_var, self.max_depth - self.osd)
        return Objective(pwt=self.pwt, depth=zaic_leq(self.domain.depth_m, self.max_depth, self.basewidth))


class GoToDepth(Behavior):
    """`depth = d1,t1:d2,t2` — go to each depth and hold it t seconds once within capture_delta."""
    kind = "BHV_GoToDepth"
    decides = ("depth",)

    def __init__(self, name=None, **params):
        self.levels: list[tuple[float, float]] = []
        self.repeat = 0
        self.arrival_delta = 1.0
        self.capture_delta = 1.0
        self.arrival_var = ""
        self._arrivals = 0
        self._ix = 0
        self._cycles = 0
        self._arrived_at: float | None = None
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "depth":
            levels = []
            for chunk in v.split(":"):
                parts = [p.strip() for p in chunk.split(",") if p.strip()]
                if not parts:
                    continue
                d = _num(parts[0])
                t = _num(parts[1]) if len(parts) > 1 else 0.0
                levels.append((d, t))
            if not levels:
                return False
            self.levels, self._ix, self._arrived_at = levels, 0, None
        elif param == "repeat":
            self.repeat = int(_num(v))
        elif param == "arrival_delta":
            self.arrival_delta = _num(v)
        elif param == "capture_delta":
            self.capture_delta = _num(v)
        elif param in ("arrival_flag", "capture_flag"):
            if not v or " " in v:
                return False
            self.arrival_var = "GTD_" + v      # MOOS posts GTD_<name> = number of arrivals
        else:
            return super().set_param(param, value)
        return True

    def on_run_state(self):
        if not self.levels:
            return None
        self.osd = self.bb.num("NAV_DEPTH", 0.0)
        target, hold = self.levels[self._ix]
        if self._arrived_at is None and abs(self.osd - target) <= self.capture_delta:
            self._arrived_at = self.time_s
            self._arrivals += 1
            if self.arrival_var:
                self.post(self.arrival_var, float(self._arrivals))
        if self._arrived_at is not None and self.time_s - self._arrived_at >= hold:
            self._ix += 1
            self._arrived_at = None
            if self._ix >= len(self.levels):
                self._cycles += 1
                if self._cycles > self.repeat:
                    self.set_complete()
                    return None
                self._ix = 0
            target, hold = self.levels[self._ix]
        return Objective(pwt=self.pwt, depth=zaic_peak(self.domain.depth_m, target, 3.0, 100.0, 50.0))


BEHAVIORS = (ConstantDepth, MaxDepth, GoToDepth)
