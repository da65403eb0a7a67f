"""Acoustic ranging to transponders: round trip (vehicle interrogates, transponder replies) or
one way (synchronised clocks, the transponder pings on a schedule).

Geometry is solved in time: the interrogation leaves the vehicle at t0, meets the transponder
(which may be on the moving ship) at t1, the reply leaves after the known turn-around at t2 and
reaches the vehicle, which has moved, at t3. The vehicle converts travel time to range with the
sound speed it believes (`sound_speed_mps` of meta.json), which differs from the water's.
Replies drop more often with range; multipath adds several metres (a longer path) and is more
likely at low grazing angles, the poor geometry of shallow water.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


SIN_10_DEG = np.sin(np.radians(10.0))


@dataclass(frozen=True)
class RangeRows:
    t: np.ndarray          # reception time (when the range becomes known)
    t_ping: np.ndarray     # interrogation (or, one way, transmission) time
    vehicle: np.ndarray    # index
    beacon: np.ndarray     # index
    range_m: np.ndarray
    true_range_m: np.ndarray
    outlier: np.ndarray


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    return np.sqrt(np.add.reduce(d * d, axis=1))     # .sum(axis=1) without its Python wrapper


def solve_replies(t0: np.ndarray, p0: np.ndarray, beacon_at: Callable[[np.ndarray], np.ndarray],
                  vehicle_at: Callable[[np.ndarray], np.ndarray], c: float, turnaround_s: float,
                  one_way: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times t2 (reply leaves), t3 (reply arrives) and the mean one-way path, for pings at t0.

    `beacon_at(t)` and `vehicle_at(t)` give (M,3) positions at times (M,).
    """
    t2, b2, t3 = reply_departure(t0, p0, beacon_at, c, turnaround_s, one_way)
    t3 = reply_arrival(t2, b2, t3, vehicle_at, c)
    return t2, t3, reply_path(t0, t2, t3, c, turnaround_s, one_way)


def reply_departure(t0: np.ndarray, p0: np.ndarray, beacon_at: Callable[[np.ndarray], np.ndarray],
                    c: float, turnaround_s: float, one_way: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first half of `solve_replies`: t2 (reply leaves), the transponder there then (M,3)
    and a first guess of t3 (the vehicle still at p0). It needs the transponder's motion and
    the vehicle at t0 only, so it is known from the ping on; what follows needs the vehicle's
    track up to the reply."""
    if one_way:
        t2 = t0
    else:
        t1 = t0 + _dist(beacon_at(t0), p0) / c
        # the transponder moves metres at most during flight: one more pass leaves micrometres
        t1 = t0 + _dist(beacon_at(t1), p0) / c
        t2 = t1 + turnaround_s
    b2 = beacon_at(t2)
    return t2, b2, t2 + _dist(b2, p0) / c


def reply_arrival(t2: np.ndarray, b2: np.ndarray, t3: np.ndarray,
                  vehicle_at: Callable[[np.ndarray], np.ndarray], c: float) -> np.ndarray:
    """t3 refined from its first guess: the reply leaving b2 at t2 meets the moving vehicle."""
    for _ in range(2):
        t3 = t2 + _dist(vehicle_at(t3), b2) / c
    return t3


def reply_path(t0: np.ndarray, t2: np.ndarray, t3: np.ndarray, c: float, turnaround_s: float,
               one_way: bool) -> np.ndarray:
    """The mean one-way path of a reply (round trip: of the two legs)."""
    return (t3 - t2) * c if one_way else 0.5 * ((t3 - t2) + (t2 - turnaround_s - t0)) * c


def corrupt(true_path_m: np.ndarray, travel_s: np.ndarray, sin_elev: np.ndarray, cfg: dict,
            c_assumed: float, t: np.ndarray, one_way: bool, rng: np.random.Generator):
    """(keep mask, measured range, outlier mask) for replies with true one-way path lengths."""
    m = len(true_path_m)
    p_drop = cfg["drop_probability"] + cfg["drop_per_km"] * true_path_m / 1000.0
    keep = (rng.random(m) >= p_drop) & (true_path_m <= cfg["max_range_m"])
    # low grazing angle (< ~10 deg): surface and bottom bounces compete with the direct path
    poor = np.minimum(np.maximum(1.0 - sin_elev / SIN_10_DEG, 0.0), 1.0)
    outlier = rng.random(m) < cfg["outlier_probability"] + cfg["outlier_poor_geometry"] * poor
    drift = cfg["clock_drift_ppm"] * 1e-6
    # one way, a clock drift is an offset growing with time; round trip, only a rate error
    tt = travel_s + (drift * t if one_way else drift * travel_s)
    tt = tt + cfg["timing_noise_s"] * rng.standard_normal(m)
    rng_m = tt * c_assumed + np.where(outlier, rng.uniform(cfg["outlier_min_m"], cfg["outlier_max_m"], m), 0.0)
    return keep, rng_m, outlier
