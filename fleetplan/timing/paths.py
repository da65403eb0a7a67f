"""Loiter laps before a run-in: how slack time is flown without stopping.

Slack time is absorbed by whole laps of a circle tangent to the run-in line at its start: the
vehicle arrives at the run-in start on the lane heading, circles, and comes back to the same
point on the same heading, so it can begin the run-in at any multiple of the lap time without
stopping. Every vehicle waiting for one pass circles with the same radius, speed and phase, so
the waiting formation is a rigid translation of the lane pattern and keeps the lane spacing.
"""

from __future__ import annotations

import math

import numpy as np

from fleetplan.timing.gaps import Gap

LAP_SEGMENTS = 24
# a lap's polyline length per metre of radius (chords of LAP_SEGMENTS equal arcs)
LAP_FACTOR = 2.0 * LAP_SEGMENTS * math.sin(math.pi / LAP_SEGMENTS)


def loiter_lap(north: float, east: float, heading_rad: float, radius_m: float, side: int) -> np.ndarray:
    """One lap (LAP_SEGMENTS + 1 vertices, first = last = the given point) of a tangent circle.

    `side` +1 turns toward increasing heading (starboard), -1 toward port.
    """
    cx = north - side * radius_m * math.sin(heading_rad)
    cy = east + side * radius_m * math.cos(heading_rad)
    a = heading_rad + side * np.linspace(0.0, 2.0 * math.pi, LAP_SEGMENTS + 1)
    pts = np.column_stack([cx + side * radius_m * np.sin(a), cy - side * radius_m * np.cos(a)])
    pts[0] = pts[-1] = (north, east)
    return pts


def approach_side(gaps: list[Gap]) -> int:
    """The side most vehicles of a pass approach from: loitering there keeps the circles off their paths' far side."""
    score = 0.0
    for g in gaps:
        h = g.end.heading_rad
        dn, de = g.start.north - g.end.north, g.start.east - g.end.east
        score += math.cos(h) * de - math.sin(h) * dn  # > 0: start lies to starboard of the run-in line
    return 1 if score >= 0 else -1


__all__ = ["LAP_FACTOR", "LAP_SEGMENTS", "approach_side", "loiter_lap"]
