"""A plan split into what the timing optimiser may not touch and what it may.

Fixed blocks are the legs the intercept geometry pins to the ship (run_in, measure, run_out)
and the calibration manoeuvre; gaps are everything between them (transits, loiters, the
launch transit and the recovery transit), which the optimiser rebuilds from scratch. A gap is
bounded by two poses: where and how the vehicle leaves one block and must enter the next.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fleetplan.plan import Plan, VehiclePlan, Waypoint

FIXED_LEGS = frozenset({"run_in", "measure", "run_out", "calibrate"})


@dataclass(frozen=True)
class Pose:
    t: float            # s since epoch
    north: float        # m
    east: float         # m
    depth: float        # m
    heading_rad: float  # from north toward east; nan when free (launch, recovery)
    speed_mps: float


@dataclass(frozen=True)
class Block:
    """Waypoints [first, last) of a vehicle whose legs are fixed; `last` is the block's end point."""

    first: int
    last: int
    pass_index: int | None   # None for a calibration block

    def waypoints(self, vehicle: VehiclePlan) -> tuple[Waypoint, ...]:
        return vehicle.waypoints[self.first:self.last]


@dataclass(frozen=True)
class Gap:
    vehicle: str
    kind: str                # "launch" (free departure), "between" (both ends fixed), "recover" (free arrival)
    start: Pose
    end: Pose
    prev_pass: int | None    # pass of the block before (None: launch or calibration)
    next_pass: int | None    # pass of the block after (None: recovery or calibration)
    recover_leg: str = "recover"  # leg name the original plan gave its final waypoint

    @property
    def group(self) -> tuple:
        """Gaps of every vehicle between the same two parts of the mission share a group."""
        return (self.kind, self.prev_pass, self.next_pass)

    @property
    def duration_s(self) -> float:
        return self.end.t - self.start.t

    def describe(self) -> str:
        if self.kind == "launch":
            return f"{self.vehicle}'s transit from launch to pass {self.next_pass}'s run-in" if self.next_pass is not None \
                else f"{self.vehicle}'s transit from launch to its calibration"
        if self.kind == "recover":
            return f"{self.vehicle}'s transit from pass {self.prev_pass}'s run-out to recovery"
        a = f"pass {self.prev_pass}'s run-out" if self.prev_pass is not None else "its calibration"
        b = f"pass {self.next_pass}'s run-in" if self.next_pass is not None else "its calibration"
        return f"{self.vehicle}'s transit from {a} to {b}"


@dataclass(frozen=True)
class VehicleLayout:
    vehicle: VehiclePlan
    blocks: tuple[Block, ...]
    gaps: tuple[Gap, ...]           # in time order; a gap sits before, between or after blocks


def _heading(a: Waypoint, b: Waypoint) -> float:
    return math.atan2(b.east - a.east, b.north - a.north)


def _end_tangent(w0: Waypoint, w1: Waypoint, w2: Waypoint) -> float:
    """Heading at w2 arriving along w1->w2: on an arc cut into chords the tangent at the end is
    the last chord turned on by half the last corner (a rigid formation's vehicles then agree)."""
    h1, h2 = _heading(w0, w1), _heading(w1, w2)
    return h2 + 0.5 * math.remainder(h2 - h1, 2 * math.pi)


def _start_tangent(w0: Waypoint, w1: Waypoint, w2: Waypoint) -> float:
    """Heading at w0 leaving along w0->w1 (the mirror of `_end_tangent`)."""
    h1, h2 = _heading(w0, w1), _heading(w1, w2)
    return h1 - 0.5 * math.remainder(h2 - h1, 2 * math.pi)


def _pose(w: Waypoint, heading_rad: float, speed_mps: float, t: float | None = None) -> Pose:
    return Pose(w.t if t is None else t, w.north, w.east, w.depth, heading_rad, speed_mps)


def layout(vehicle: VehiclePlan) -> VehicleLayout:
    wps = vehicle.waypoints
    n = len(wps)
    blocks: list[Block] = []
    i = 0
    while i < n - 1:
        if wps[i].leg in FIXED_LEGS:
            j = i
            while j < n - 1 and wps[j].leg in FIXED_LEGS and _same_block(wps[i], wps[j]):
                j += 1
            blocks.append(Block(i, j, wps[i].pass_index if wps[i].leg != "calibrate" else None))
            i = j
        else:
            i += 1
    gaps: list[Gap] = []
    if not blocks:
        return VehicleLayout(vehicle, (), ())
    nan = float("nan")
    first = blocks[0]
    if first.first > 0:
        a = wps[first.first]
        gaps.append(Gap(vehicle.name, "launch", _pose(wps[0], nan, 0.0),
                        _pose(a, _block_start_heading(wps, first), a.speed),
                        None, first.pass_index))
    for b0, b1 in zip(blocks, blocks[1:]):
        if b0.last == b1.first:
            continue  # chained directly: nothing free between them
        e, s = wps[b0.last], wps[b1.first]
        gaps.append(Gap(vehicle.name, "between",
                        _pose(e, _block_end_heading(wps, b0), wps[b0.last - 1].speed),
                        _pose(s, _block_start_heading(wps, b1), s.speed),
                        b0.pass_index, b1.pass_index))
    last = blocks[-1]
    if last.last < n - 1:
        e = wps[last.last]
        gaps.append(Gap(vehicle.name, "recover",
                        _pose(e, _block_end_heading(wps, last), wps[last.last - 1].speed),
                        _pose(wps[-1], nan, 0.0), last.pass_index, None, recover_leg=wps[-1].leg))
    return VehicleLayout(vehicle, tuple(blocks), tuple(gaps))


def _block_end_heading(wps, b: Block) -> float:
    if b.last - b.first >= 2:
        return _end_tangent(wps[b.last - 2], wps[b.last - 1], wps[b.last])
    return _heading(wps[b.last - 1], wps[b.last])


def _block_start_heading(wps, b: Block) -> float:
    if b.last - b.first >= 2:
        return _start_tangent(wps[b.first], wps[b.first + 1], wps[b.first + 2])
    return _heading(wps[b.first], wps[b.first + 1])


def _same_block(a: Waypoint, b: Waypoint) -> bool:
    """Legs of one pass (or one calibration) form one block; a new pass starts a new one."""
    if a.leg == "calibrate" or b.leg == "calibrate":
        return a.leg == b.leg
    return a.pass_index == b.pass_index


def plan_layouts(plan: Plan) -> tuple[VehicleLayout, ...]:
    return tuple(layout(v) for v in plan.vehicles)
