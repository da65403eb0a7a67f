"""A kinematic vehicle driven by the helm, used by the helm's tests (and tested itself here).

Heading, speed and depth move toward the helm's desires at bounded rates; position integrates
speed along the compass heading (x east, y north).  All-stop brings the speed down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from behaviors.helm import Helm


@dataclass
class KinematicVehicle:
    x_m: float = 0.0
    y_m: float = 0.0
    heading_deg: float = 0.0
    speed_mps: float = 0.0
    depth_m: float = 0.0
    turn_rate_dps: float = 15.0
    accel_mps2: float = 0.3
    dive_rate_mps: float = 0.3

    def step(self, dt_s: float, heading_deg, speed_mps, depth_m) -> None:
        if heading_deg is not None:
            dh = (heading_deg - self.heading_deg + 180.0) % 360.0 - 180.0
            lim = self.turn_rate_dps * dt_s
            self.heading_deg = (self.heading_deg + max(-lim, min(lim, dh))) % 360.0
        if speed_mps is not None:
            lim = self.accel_mps2 * dt_s
            self.speed_mps += max(-lim, min(lim, speed_mps - self.speed_mps))
        if depth_m is not None:
            lim = self.dive_rate_mps * dt_s
            self.depth_m += max(-lim, min(lim, depth_m - self.depth_m))
        h = math.radians(self.heading_deg)
        self.x_m += self.speed_mps * dt_s * math.sin(h)
        self.y_m += self.speed_mps * dt_s * math.cos(h)

    def report(self, helm: Helm) -> None:
        helm.bb.set_nav(self.x_m, self.y_m, self.heading_deg, self.speed_mps, self.depth_m)


def fly(helm: Helm, vehicle: KinematicVehicle, t_end_s: float, dt_s: float = 0.1, t0_s: float = 0.0,
        until=None, each=None):
    """Run helm and vehicle together; returns the list of decisions.  `until(helm, t)` stops early."""
    decisions = []
    t = t0_s
    while t <= t_end_s + 1e-9:
        vehicle.report(helm)
        if each is not None:
            each(helm, t)
        d = helm.step(t)
        decisions.append(d)
        vehicle.step(dt_s, d.heading_deg, d.speed_mps, d.depth_m)
        if until is not None and until(helm, t):
            break
        t += dt_s
    return decisions


def test_vehicle_turns_no_faster_than_its_turn_rate():
    v = KinematicVehicle(heading_deg=0.0, turn_rate_dps=10.0)
    v.step(1.0, 90.0, 0.0, None)
    assert v.heading_deg == 10.0
    v.step(1.0, 350.0, 0.0, None)   # the short way round, through north
    assert v.heading_deg == 0.0
