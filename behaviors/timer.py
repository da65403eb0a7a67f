"""BHV_Timer: no objective; runs under its conditions until its `duration` ends (endflags)."""

from __future__ import annotations

from behaviors.behavior import Behavior


class Timer(Behavior):
    kind = "BHV_Timer"

    def __init__(self, name=None, **params):
        self.var_status_idle = ""
        self.var_status_running = ""
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "var_status_idle":
            self.var_status_idle = v
        elif param == "var_status_running":
            self.var_status_running = v
        elif param == "status_suffix":
            pass
        else:
            return super().set_param(param, value)
        return True

    def on_idle_state(self):
        if self.var_status_idle:
            rem = self.duration_remaining()
            self.post(self.var_status_idle, rem if rem is not None else -1.0)

    def on_run_state(self):
        if self.var_status_running:
            rem = self.duration_remaining()
            self.post(self.var_status_running, rem if rem is not None else -1.0)
        return None


BEHAVIORS = (Timer,)
