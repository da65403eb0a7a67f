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


def retime_of_command(payload: bytes | str) -> dict | None:
    """The re-timing a dispatcher command carries (`{"t", "pass", "delta_s", ...}`), or None.

    The simulator is the fleet's modem: every RETIME that can reach a vehicle passes through
    it, so its own list of those it carried is the run's complete record of re-timings (the
    dispatcher's account arrives only after the world has stopped, and may not arrive)."""
    import json

    try:
        doc = json.loads(payload)
    except (ValueError, TypeError, UnicodeDecodeError):
        return None
    rt = doc.get("retime") if isinstance(doc, dict) else None
    if not isinstance(rt, dict) and isinstance(doc, dict) and isinstance(doc.get("updates"), dict):
        rt = doc["updates"].get("retime")            # the form before behaviour updates
    if not isinstance(rt, dict):
        return None
    try:
        rec = {"t": float(rt["t_now"]), "pass": int(rt["pass"]), "delta_s": float(rt["delta_s"])}
    except (KeyError, TypeError, ValueError):
        return None
    if isinstance(rt.get("ship_late_s"), (int, float)):
        rec["ship_late_s"] = float(rt["ship_late_s"])
    return rec


# -- re-timing as behaviour updates ---------------------------------------------------------------
# The vehicle keeps flying the helm its mission built (its legs numbered as delivered, the legs
# flown complete); a re-timing changes only parameters of the legs ahead: each LaneRun's
# `gate_time`, the `points` and `speed` of the waypoint legs the new timing reshapes (the
# loiter's extra laps, the warped transit), a loiter's hand-over deadline, the OpRegion's
# `max_time`. These are MOOS `updates` strings ("param=value # param=value") per behaviour.

_MATCH_M = 1e-3


def _runs(legs):
    """Consecutive non-lane legs grouped by kind, per segment between lanes:
    [(lane_key or None, [(kind, [legs])...])] with the lane that closes each segment."""
    segs, cur = [], []
    for lg in legs:
        if lg.kind == "lane":
            segs.append(((lg.pass_index, lg.lane), cur))
            cur = []
            continue
        if cur and cur[-1][0] == lg.kind:
            cur[-1][1].append(lg)
        else:
            cur.append((lg.kind, [lg]))
    segs.append((None, cur))
    return segs


def _section_points(run_legs):
    """A kind run's waypoints end to end (each leg repeats the last one's end point)."""
    out = []
    for lg in run_legs:
        out.extend(lg.waypoints if not out else lg.waypoints[1:])
    return out


def leg_targets(mission_plan: Plan, plan: Plan, name: str, t_now: float) -> dict | None:
    """What the time-dependent parameters of the delivered mission's behaviours should be for
    `plan`, from `t_now` on: {"updates": {behaviour: {param: text}}, "deadlines": {leg: t}}.
    None when `plan`'s legs do not map onto the mission's (then the helm must be rebuilt)."""
    from fleetplan.agent.mission import MissionOptions, _fmt, _pts, _xy, lane_geometry, legs_of

    opts = MissionOptions()
    fleet = plan.survey.get("fleet", {}) if isinstance(plan.survey, dict) else {}
    speeds = (fleet.get("speed_mps") if isinstance(fleet, dict) else None) or [0.5, 1.5, 2.0]
    v_min, v_max = float(speeds[0]), float(speeds[-1])
    single = len(plan.vehicles) == 1
    old, new = legs_of(mission_plan.vehicle(name)), legs_of(plan.vehicle(name))
    so, sn = _runs(old), _runs(new)
    if [k for k, _ in so] != [k for k, _ in sn]:
        return None
    out: dict[str, dict[str, str]] = {}
    deadlines: dict[int, float] = {}
    lanes_new = {(lg.pass_index, lg.lane): lg for lg in new if lg.kind == "lane"}
    for lg in old:
        if lg.kind == "lane":
            g = lane_geometry(plan, lanes_new[(lg.pass_index, lg.lane)])
            if g["gate_time"] > t_now:
                out[f"leg{lg.index:03d}_lane_p{lg.pass_index}"] = {"gate_time": f"{g['gate_time']:.2f}"}
    for (_, ro), (_, rn) in zip(so, sn):
        if [k for k, _ in ro] != [k for k, _ in rn]:
            return None
        for (kind, olegs), (_, nlegs) in zip(ro, rn):
            pts = _section_points(nlegs)
            cursor = 0
            for i, lg in enumerate(olegs):
                if i == len(olegs) - 1:
                    end = len(pts) - 1
                else:
                    e = lg.waypoints[-1]
                    end = next((j for j in range(cursor + 1, len(pts))
                                if math.hypot(pts[j].north - e.north, pts[j].east - e.east) < _MATCH_M), None)
                    if end is None:
                        return None
                sec = pts[cursor:end + 1]
                cursor = end
                if len(sec) < 2 or sec[-1].t <= t_now + 1e-6:
                    continue                 # flown already: left as it is
                if kind == "loiter" and single:
                    out[f"leg{lg.index:03d}_rendezvous"] = {"arrival_time": f"{sec[-1].t:.2f}"}
                    continue
                started = sec[0].t < t_now
                ahead = [w for w in sec if w.t > t_now + 1e-6] if started else list(sec[1:])
                # one speed for the behaviour: the section's path over its time (a re-timed
                # section mixes warped pieces and loiter laps flown at another speed)
                t0 = t_now if started else sec[0].t
                here = sec[0]
                if started:
                    k = max(j for j, w in enumerate(sec) if w.t <= t_now + 1e-6)
                    a, b = sec[k], sec[min(k + 1, len(sec) - 1)]
                    f = 0.0 if b.t <= a.t else (t_now - a.t) / (b.t - a.t)
                    here = type("P", (), {"north": a.north + f * (b.north - a.north),
                                          "east": a.east + f * (b.east - a.east)})()
                path = [here] + ahead
                length = sum(math.hypot(q.north - p.north, q.east - p.east) for p, q in zip(path, path[1:]))
                speed = min(v_max, max(v_min, length / max(sec[-1].t - t0, 1e-3)))
                out[f"leg{lg.index:03d}_{kind}"] = {"points": _pts([_xy(w) for w in ahead]),
                                                    "speed": _fmt(speed)}
                if kind == "loiter":
                    deadlines[lg.index] = float(sec[-1].t)
    vp = plan.vehicle(name)
    out["opregion"] = {"max_time": _fmt(vp.waypoints[-1].t - vp.waypoints[0].t + opts.time_margin_s)}
    return {"updates": out, "deadlines": deadlines}


def retime_updates(mission_plan: Plan, before: Plan, after: Plan, name: str, t_now: float) -> dict | None:
    """The behaviour `updates` that take a helm flying `before` to `after` (see `leg_targets`):
    {"updates": {behaviour: "param=value # param=value"}, "deadlines": {leg: t}}, or None when
    the legs do not map (the helm is then rebuilt from the new plan)."""
    a, b = leg_targets(mission_plan, before, name, t_now), leg_targets(mission_plan, after, name, t_now)
    if a is None or b is None:
        return None
    updates = {}
    for bhv, params in b["updates"].items():
        prev = a["updates"].get(bhv, {})
        diff = [f"{p}={v}" for p, v in params.items() if prev.get(p) != v]
        if diff:
            updates[bhv] = " # ".join(diff)
    deadlines = {k: t for k, t in b["deadlines"].items() if a["deadlines"].get(k) != t}
    return {"updates": updates, "deadlines": deadlines}
