"""The closed-form Dubins words (Dubins 1957; Shkel & Lumelsky 2001), free of any frame.

In a plane with coordinates (x, y) and heading theta measured from x toward y, the shortest
path of bounded curvature between two poses is one of six words of arcs that increase theta
("L"), arcs that decrease it ("R") and straights ("S"). With the start at the origin of the
chord, `alpha` and `beta` the start and end headings relative to the chord and `d` the chord
length in turn radii, each word that exists has normalised segment lengths (t, p, q).

The planner (`fleetplan.transit`, NED with a math-frame conversion) and the timing optimiser
(`fleetplan.timing.dubins`, north/east) map their own frames onto this one and check every
word by flying it, so the algebra lives once.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def mod2pi(a: float) -> float:
    return a - TWO_PI * math.floor(a / TWO_PI)


def words(alpha: float, beta: float, d: float) -> list[tuple[str, tuple[float, float, float]]]:
    """(word, (t, p, q)) for each Dubins word that exists, lengths in turn radii."""
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    cab = math.cos(alpha - beta)
    out = []
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 >= 0:
        tmp = math.atan2(cb - ca, d + sa - sb)
        out.append(("LSL", (mod2pi(-alpha + tmp), math.sqrt(p2), mod2pi(beta - tmp))))
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 >= 0:
        tmp = math.atan2(ca - cb, d - sa + sb)
        out.append(("RSR", (mod2pi(alpha - tmp), math.sqrt(p2), mod2pi(-beta + tmp))))
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out.append(("LSR", (mod2pi(-alpha + tmp), p, mod2pi(-beta + tmp))))
    p2 = -2 + d * d + 2 * cab - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out.append(("RSL", (mod2pi(alpha - tmp), p, mod2pi(beta - tmp))))
    tmp = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
    if abs(tmp) <= 1:
        p = mod2pi(TWO_PI - math.acos(tmp))
        t = mod2pi(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
        out.append(("RLR", (t, p, mod2pi(alpha - beta - t + p))))
    tmp = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
    if abs(tmp) <= 1:
        p = mod2pi(TWO_PI - math.acos(tmp))
        t = mod2pi(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
        out.append(("LRL", (t, p, mod2pi(beta - alpha - t + p))))
    return out
