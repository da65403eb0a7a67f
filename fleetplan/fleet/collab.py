"""Formation keeping on a pass: trim a vehicle's speed from its neighbours' reports.

The line abreast is kept by each vehicle's own gate timing (BHV_LaneRun passes its gate at the
planned time); what this adds is a correction from what the neighbours actually do: the
vehicle's position along the lane is compared with its neighbours' (their latest reports
dead-reckoned to now, projected on the lane direction), and a proportional trim closes the gap,
bounded so it never fights the gate timing by more than `max_trim_mps`:

    trim = clip(-gain * (s_own - mean(s_neighbours)), -max_trim, +max_trim)

A pure function of data; `lane_speed_update(...)` turns it into a behaviour `updates` string
(`speed=...`) for the LaneRun of the pass being flown. Reports older than `max_age_s` are ignored
(a muted neighbour does not drag the line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Report:
    name: str
    t: float
    north: float
    east: float
    heading_deg: float
    speed: float


@dataclass(frozen=True)
class FormationGains:
    gain_per_s: float = 0.05          # m/s of trim per metre out of line
    max_trim_mps: float = 0.2
    max_age_s: float = 20.0
    max_lateral_m: float = 30.0       # neighbours farther to the side are on another pass


def along(lane_heading_deg: float, north: float, east: float) -> float:
    h = math.radians(lane_heading_deg)
    return north * math.cos(h) + east * math.sin(h)


def across(lane_heading_deg: float, north: float, east: float) -> float:
    h = math.radians(lane_heading_deg)
    return -north * math.sin(h) + east * math.cos(h)


def dead_reckon(r: Report, t: float) -> tuple[float, float]:
    dt = max(0.0, t - r.t)
    h = math.radians(r.heading_deg)
    return r.north + r.speed * dt * math.cos(h), r.east + r.speed * dt * math.sin(h)


def speed_trim(own: Report, neighbours: list[Report], lane_heading_deg: float, t: float,
               gains: FormationGains = FormationGains()) -> float:
    """The speed correction (m/s) that brings `own` abreast of its neighbours on the lane."""
    n0, e0 = dead_reckon(own, t)
    s0, c0 = along(lane_heading_deg, n0, e0), across(lane_heading_deg, n0, e0)
    gaps = []
    for r in neighbours:
        if r.name == own.name or t - r.t > gains.max_age_s:
            continue
        n, e = dead_reckon(r, t)
        if abs(across(lane_heading_deg, n, e) - c0) > gains.max_lateral_m:
            continue
        gaps.append(s0 - along(lane_heading_deg, n, e))
    if not gaps:
        return 0.0
    trim = -gains.gain_per_s * sum(gaps) / len(gaps)
    return max(-gains.max_trim_mps, min(gains.max_trim_mps, trim))


def lane_speed_update(nominal_mps: float, trim_mps: float, speed_min: float, speed_max: float) -> str:
    """A LaneRun `updates` string for the trimmed speed."""
    return f"speed={max(speed_min, min(speed_max, nominal_mps + trim_mps)):.3f}"
