"""A vehicle's plan as legs: the straight segments between consecutive waypoints, and runs of them.

CONTRACTS.md: between consecutive waypoints a vehicle moves in a straight line at constant
speed, and a waypoint's `leg` names the leg that starts at it, so each segment is one leg of
the schedule. Vehicle stacks without timing (MOOS-IvP) fly runs of segments that share kind,
speed, depth, pass and lane as one polyline behaviour: a `LegGroup`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fleetplan.plan import VehiclePlan, Waypoint

# Below this a segment does not move the vehicle (a dwell in the plan, or a duplicate point).
MIN_SEGMENT_M = 0.01
SPEED_TOLERANCE_MPS = 0.01   # the MOOS helm's speed resolution in the exported domain
MIN_LEG_M = 2.0               # shorter than a capture radius: not worth a behaviour of its own


@dataclass(frozen=True)
class Segment:
    vehicle: str
    index: int          # of its start waypoint in the vehicle's list
    start: Waypoint
    end: Waypoint

    @property
    def kind(self) -> str:
        return self.start.leg

    @property
    def duration_s(self) -> float:
        return self.end.t - self.start.t

    @property
    def length_m(self) -> float:
        return math.hypot(self.end.north - self.start.north, self.end.east - self.start.east)

    @property
    def path_m(self) -> float:
        """Distance through the water, dives and climbs included (what the speed is over)."""
        return math.hypot(self.length_m, self.end.depth - self.start.depth)

    @property
    def speed_mps(self) -> float:
        """The leg's speed: the plan's, or path over duration when the plan left it at 0."""
        if self.start.speed > 0:
            return self.start.speed
        return self.path_m / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def moves(self) -> bool:
        return self.length_m >= MIN_SEGMENT_M


@dataclass(frozen=True)
class LegGroup:
    number: int                       # 1-based; the `LEG` counter value in a .bhv
    segments: tuple[Segment, ...]
    speed_mps: float                  # what the behaviour flies: its main segments' length / time

    @property
    def first(self) -> Segment:
        return self.segments[0]

    @property
    def last(self) -> Segment:
        return self.segments[-1]

    @property
    def kind(self) -> str:
        return self.last.kind

    @property
    def pass_index(self) -> int | None:
        return self.last.start.pass_index

    @property
    def lane(self) -> int | None:
        return self.last.start.lane

    @property
    def depth_m(self) -> float:
        """Depth the group is flown at: where its segments end (a dive reaches it on the way)."""
        return self.last.end.depth

    @property
    def length_m(self) -> float:
        return sum(s.length_m for s in self.segments)

    @property
    def path_m(self) -> float:
        return sum(s.path_m for s in self.segments)

    @property
    def t_start(self) -> float:
        return self.first.start.t

    @property
    def t_end(self) -> float:
        return self.last.end.t


def segments(vehicle: VehiclePlan) -> list[Segment]:
    wps = vehicle.waypoints
    return [Segment(vehicle.name, i, wps[i], wps[i + 1]) for i in range(len(wps) - 1)]


def _same_leg(a: Segment, b: Segment, speed_tol_mps: float) -> bool:
    return (a.kind == b.kind and a.start.pass_index == b.start.pass_index
            and a.start.lane == b.start.lane and abs(a.speed_mps - b.speed_mps) <= speed_tol_mps
            and abs(a.end.depth - b.end.depth) < 0.01 and a.index + 1 == b.index)


def _mean_speed(segs) -> float:
    """Time-weighted mean of the planned speeds: flown at it, the run takes its planned time."""
    t = sum(s.duration_s for s in segs)
    return sum(s.speed_mps * s.duration_s for s in segs) / t if t > 0 else segs[0].speed_mps


def leg_groups(vehicle: VehiclePlan, *, speed_tol_mps: float = SPEED_TOLERANCE_MPS,
               min_leg_m: float = MIN_LEG_M) -> list[LegGroup]:
    """Runs of moving segments with the same kind, pass, lane, end depth and speed (within
    `speed_tol_mps`; the run flies their mean, which keeps its planned duration). A run shorter
    than `min_leg_m` (a waypoint the planner put a metre or two from the next, e.g. where a
    dive starts) joins the run after it: a behaviour for it would finish the moment it started."""
    runs: list[list[Segment]] = []
    for seg in segments(vehicle):
        if not seg.moves:
            continue
        if runs and _same_leg(runs[-1][-1], seg, speed_tol_mps):
            runs[-1].append(seg)
        else:
            runs.append([seg])
    merged: list[tuple[list[Segment], float]] = []
    carry: list[Segment] = []
    for run in runs:
        if sum(s.length_m for s in run) < min_leg_m:
            carry += run
            continue
        merged.append((carry + run, _mean_speed(run)))
        carry = []
    if carry:                               # short pieces at the very end join the last run
        if merged:
            segs, v = merged.pop()
            merged.append((segs + carry, v))
        else:
            merged.append((carry, _mean_speed(carry)))
    return [LegGroup(n, tuple(segs), v) for n, (segs, v) in enumerate(merged, start=1)]


def group_of_segment(vehicle: VehiclePlan) -> dict[int, int]:
    """Segment index -> the LEG number that flies it (segments that do not move are absent)."""
    return {s.index: g.number for g in leg_groups(vehicle) for s in g.segments}
