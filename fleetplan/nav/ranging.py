"""Acoustic round-trip ranging: what a reply's `range_m` means, as a function of the vehicle's state.

A vehicle interrogates at t_send, the transponder hears the ping, waits its turnaround and
replies; the vehicle hears the reply at t_recv. The modem reports half the two-way travel time
(less the turnaround) times the sound speed it assumes. The vehicle moves during the round
trip, so the reported range is the mean of the outbound and the return legs, each a slant
range (eq. 21 used one slant range at the update time); a wrong sound speed scales every range
by the same factor (`kappa` = assumed sound speed / true sound speed).

Time stamp convention (CONTRACTS.md leaves it open; docs/navigation.md): `t` in `ranges.csv` is
the reception time t_recv, when the range becomes known — unless `meta.json` says
`"range_time": "send"`, in which case `t` is the interrogation time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

DEFAULT_SOUND_SPEED_MPS = 1480.0  # fresh water near 15 °C; the paper's site is a lake


class RangePrediction(NamedTuple):
    range_m: float      # predicted reported range
    d_north: float      # d range / d vehicle north at the stamp time
    d_east: float       # d range / d vehicle east
    d_kappa: float      # d range / d kappa (the sound-speed scale)
    geometric_m: float  # mean of the two legs, before the scale


def predict_round_trip(north_m: float, east_m: float, depth_m: float,
                       vel_north_mps: float, vel_east_mps: float,
                       beacon_north_m: float, beacon_east_m: float, beacon_depth_m: float,
                       kappa: float, sound_speed_mps: float = DEFAULT_SOUND_SPEED_MPS,
                       turnaround_s: float = 0.0, stamp: str = "receive",
                       travel_s: float | None = None) -> RangePrediction:
    """Reported range for a vehicle at (north, east, depth) at the stamp time moving at (vn, ve).

    The transponder's position is the one at the reply time; a ship-borne transponder moves
    little during the sub-second round trip, so one position serves both legs.
    """
    dn0 = north_m - beacon_north_m
    de0 = east_m - beacon_east_m
    dz = depth_m - beacon_depth_m
    r0 = math.sqrt(dn0 * dn0 + de0 * de0 + dz * dz)
    if travel_s is None:  # logs that record the interrogation time (t_ping) give it exactly
        travel_s = 2.0 * r0 / sound_speed_mps + turnaround_s
    # the other end of the round trip: before the stamp (receive) or after it (send)
    sign = -1.0 if stamp == "receive" else 1.0
    dn1 = dn0 + sign * vel_north_mps * travel_s
    de1 = de0 + sign * vel_east_mps * travel_s
    r1 = math.sqrt(dn1 * dn1 + de1 * de1 + dz * dz)
    r0 = max(r0, 1e-6)
    r1 = max(r1, 1e-6)
    geometric = 0.5 * (r0 + r1)
    return RangePrediction(kappa * geometric,
                           0.5 * kappa * (dn0 / r0 + dn1 / r1),
                           0.5 * kappa * (de0 / r0 + de1 / r1),
                           geometric, geometric)


def reply_time_offset_s(range_m: float, sound_speed_mps: float = DEFAULT_SOUND_SPEED_MPS,
                        stamp: str = "receive", turnaround_s: float = 0.0) -> float:
    """When the transponder replied, relative to the stamp (where to look up a moving one)."""
    one_way = range_m / sound_speed_mps
    return -one_way if stamp == "receive" else one_way + turnaround_s


def trilaterate(ranges: list[tuple[float, float, float, float]], depth_m: float,
                start: tuple[float, float] | None = None,
                iterations: int = 15) -> tuple[float, float, float] | None:
    """Least-squares horizontal fix from slant ranges [(range, bn, be, bz), ...] at a known depth.

    Returns (north, east, rms residual) or None when fewer than three distinct transponders
    or the geometry is degenerate. Gauss-Newton from the transponders' centroid (or `start`).
    """
    beacons = {(round(bn, 1), round(be, 1)) for _, bn, be, _ in ranges}
    if len(beacons) < 3:
        return None
    if start is None:
        n = sum(b[1] for b in ranges) / len(ranges)
        e = sum(b[2] for b in ranges) / len(ranges)
    else:
        n, e = start
    for _ in range(iterations):
        a11 = a12 = a22 = g1 = g2 = 0.0
        for r, bn, be, bz in ranges:
            horiz2 = max(r * r - (depth_m - bz) ** 2, 0.0)
            dn, de = n - bn, e - be
            d = math.hypot(dn, de) or 1e-6
            res = math.sqrt(horiz2) - d
            jn, je = dn / d, de / d
            a11 += jn * jn
            a12 += jn * je
            a22 += je * je
            g1 += jn * res
            g2 += je * res
        det = a11 * a22 - a12 * a12
        if det < 1e-6 * max(a11 + a22, 1e-12) ** 2:
            return None
        step_n = (a22 * g1 - a12 * g2) / det
        step_e = (a11 * g2 - a12 * g1) / det
        n += step_n
        e += step_e
        if abs(step_n) + abs(step_e) < 1e-4:
            break
    rss = 0.0
    for r, bn, be, bz in ranges:
        horiz = math.sqrt(max(r * r - (depth_m - bz) ** 2, 0.0))
        rss += (horiz - math.hypot(n - bn, e - be)) ** 2
    return n, e, math.sqrt(rss / len(ranges))
