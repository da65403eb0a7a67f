"""Keeping a MAVLink vehicle on the plan's schedule by speed alone.

A mission flown by an autopilot has waypoints and leg speeds but no times: turns, accelerations
and acceptance radii make it drift ahead of or behind the plan (tens of metres over a survey,
measured in tests/bench/bench_mavlink.py), while the ship's pass is timed to the second. The
native agent keeps time itself; for an autopilot the bridge does it from the vehicle's
telemetry: it measures how far along the planned path the vehicle is against where the plan
has it now, and sets the speed (MAV_CMD_DO_CHANGE_SPEED) to the leg's planned speed plus
`gain_per_s` times that lag, within the fleet's speed limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleetplan.plan import Plan, VehiclePlan

MOVING_MPS = 0.05       # a planned speed below this is a wait: the autopilot holds (param1)


@dataclass(frozen=True)
class Schedule:
    t: np.ndarray          # planned time at each waypoint
    s: np.ndarray          # path length (3-D, through the water) at each waypoint
    pts: np.ndarray        # (n, 3) north, east, depth
    vmin: float
    vmax: float
    gain_per_s: float

    @classmethod
    def of(cls, vehicle: VehiclePlan, *, vmin: float = 0.3, vmax: float = 2.0,
           gain_per_s: float = 0.05) -> "Schedule":
        pts = np.array([[w.north, w.east, w.depth] for w in vehicle.waypoints], float)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        return cls(np.array([w.t for w in vehicle.waypoints], float),
                   np.concatenate([[0.0], np.cumsum(seg)]), pts, vmin, vmax, gain_per_s)

    @classmethod
    def for_plan(cls, plan: Plan, vehicle: VehiclePlan, **kw) -> "Schedule":
        """Speed limits from the plan's `survey.fleet.speed_mps` ([min, cruise, max]) when recorded."""
        sp = ((plan.survey or {}).get("fleet") or {}).get("speed_mps")
        if isinstance(sp, (list, tuple)) and len(sp) == 3:
            kw.setdefault("vmin", float(sp[0]))
            kw.setdefault("vmax", float(sp[2]))
        return cls.of(vehicle, **kw)

    def progress(self, north: float, east: float, depth: float, near: int | None = None) -> float:
        """Path length at the point of the plan nearest (north, east, depth); `near` (a segment
        index, e.g. from the mission item being flown) keeps a path that crosses itself honest."""
        n = len(self.pts) - 1
        lo, hi = (0, n) if near is None else (max(0, near - 2), min(n, near + 3))
        p = np.array([north, east, depth])
        a, b = self.pts[lo:hi], self.pts[lo + 1:hi + 1]
        ab = b - a
        L2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
        u = np.clip(((p - a) * ab).sum(axis=1) / L2, 0.0, 1.0)
        d = np.linalg.norm(a + u[:, None] * ab - p, axis=1)
        k = int(np.argmin(d))
        return float(self.s[lo + k] + u[k] * math.sqrt(L2[k]))

    def planned(self, t: float) -> tuple[float, float]:
        """(path length, speed) the plan has at time t."""
        s = float(np.interp(t, self.t, self.s))
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        dt = self.t[k + 1] - self.t[k]
        v = (self.s[k + 1] - self.s[k]) / dt if dt > 0 else 0.0
        return s, float(v)

    def speed_command(self, t: float, north: float, east: float, depth: float,
                      near: int | None = None) -> tuple[float | None, float]:
        """(speed to command or None during a planned wait or outside the plan's times, lag in m:
        positive when the vehicle is behind)."""
        s_plan, v_plan = self.planned(t)
        lag = s_plan - self.progress(north, east, depth, near)
        if t < self.t[0] or t > self.t[-1] or v_plan < MOVING_MPS:
            return None, lag
        return float(np.clip(v_plan + self.gain_per_s * lag, self.vmin, self.vmax)), lag
