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


def lane_demand_mps(along_m: float, gate_time_s: float | None, t: float, nominal_mps: float) -> float:
    """The speed a LaneRun asks for by itself: before its gate, the distance to the gate over
    the time left (its gate timing), after it the nominal speed."""
    if gate_time_s is not None and along_m < 0.0:
        t_left = gate_time_s - t
        return math.inf if t_left <= 0 else -along_m / t_left
    return nominal_mps


def lane_trim_update(demand_mps: float, speed_min: float, speed_max: float, trim_mps: float) -> str:
    """A LaneRun `updates` string for its own demand (`lane_demand_mps`, within the lane's
    limits) plus the formation trim, held by pinning its limits to it until the next trim: the
    trim acts whether the gate timing is free (the line closes on its gate) or pinned to a
    limit (a line that cannot all make its gate time, all at the top speed or all at the
    least, still closes up: the one ahead eases off). Within [speed_min, speed_max]."""
    base = max(speed_min, min(speed_max, demand_mps))
    v = max(speed_min, min(speed_max, base + trim_mps))
    return f"speed={v:.3f} # speed_min={v:.3f} # speed_max={v:.3f}"


def lane_restore_update(nominal_mps: float, speed_min: float, speed_max: float) -> str:
    """The LaneRun's own speeds back (its limits unpinned)."""
    return f"speed={nominal_mps:.3f} # speed_min={speed_min:.3f} # speed_max={speed_max:.3f}"


def line_spread_m(tracks: dict, lane_heading_deg: float, t0: float, t1: float, dt_s: float = 1.0,
                  planned: dict | None = None) -> float:
    """The mean along-track spread (m, largest minus smallest) of a line abreast over [t0, t1]:
    `tracks` maps each vehicle to (t, north, east) arrays (its true track); `planned`, the same
    for its planned track, takes out what the plan itself staggers."""
    import numpy as np

    ts = np.arange(t0, t1 + 1e-9, dt_s)
    if len(ts) == 0 or len(tracks) < 2:
        return 0.0
    cols = []
    for name, (t, n, e) in tracks.items():
        s = along(lane_heading_deg, np.interp(ts, t, n), np.interp(ts, t, e))
        if planned is not None and name in planned:
            pt, pn, pe = planned[name]
            s = s - along(lane_heading_deg, np.interp(ts, pt, pn), np.interp(ts, pt, pe))
        cols.append(s)
    a = np.vstack(cols)
    return float(np.mean(a.max(axis=0) - a.min(axis=0)))
