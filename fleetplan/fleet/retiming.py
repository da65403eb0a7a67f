"""Re-timing a plan in flight, identically on the dispatcher and aboard every vehicle.

The dispatcher decides (the ship will be `delta_s` late at pass k) and sends a 24-byte RETIME
frame; each vehicle re-times the plan it was given with `fleetplan.timing.retime` from the
same inputs (t quantised as the frame carries it) and so reaches the same plan, then regenerates
its mission for the legs not yet flown. A re-timing thus costs one acoustic slot instead of
every changed leg's points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from fleetplan.plan import Plan
from fleetplan.spec import FleetSection


@dataclass(frozen=True)
class FleetOnly:
    """What `retime` reads of a survey spec: its [fleet] table."""
    fleet: FleetSection


def fleet_spec(plan: Plan) -> FleetOnly:
    raw = plan.survey.get("fleet", {}) if isinstance(plan.survey, dict) else {}
    names = {f.name for f in fields(FleetSection)}
    kw = {k: v for k, v in raw.items() if k in names and k not in ("vehicles", "launch")}
    if "speed_mps" in kw:
        kw["speed_mps"] = tuple(float(x) for x in kw["speed_mps"])
    return FleetOnly(FleetSection(vehicles=tuple(v.name for v in plan.vehicles), **kw))


def apply_retime(plan: Plan, original: Plan, *, t_now: float, pass_index: int, delta_s: float) -> Plan:
    """`plan` re-timed so that pass k's gate is `delta_s` after its time in `original`."""
    from fleetplan.timing.retime import retime

    gate0 = next(p.t_gate for p in original.passes if p.index == pass_index)
    return retime(plan, fleet_spec(plan), t_now=t_now, pass_index=pass_index, t_gate_new=gate0 + delta_s)


def run_in_start(plan: Plan, pass_index: int) -> float:
    """The earliest planned start of pass k's run-in over the fleet (re-timing must come before)."""
    ts = [w.t for v in plan.vehicles for w in v.waypoints if w.pass_index == pass_index and w.leg == "run_in"]
    return min(ts) if ts else math.inf
