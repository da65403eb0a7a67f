"""An autopilot's guidance as a helm, for dry runs of a mixed fleet in sim_stub's world.

`AutopilotGuidance` flies a vehicle's MAVLink mission (the items `plan_mission` uploads) the
way ArduSub's waypoint navigation does: along the straight line from the previous waypoint to
the next in three dimensions (a lookahead point on the line, so a cross current or an offset
start is steered out), a waypoint reached inside its acceptance radius (param2) or once passed,
DO_CHANGE_SPEED items setting the speed, param1 hold times; plus the bridge's schedule keeper
(fleetplan.mavlink.schedule) commanding the speed once a second, as MAV_CMD_DO_CHANGE_SPEED
would arrive from the bridge.

It has the helm interface `fleetplan.agent.agent.Agent` drives (a blackboard `bb`, `post`,
`step(now) -> Decision`), so a dry run gives it the native vehicle's dynamics, sensors,
navigation filter (standing in for the autopilot's EKF) and controllers, and only the guidance
differs: what a MAVLink vehicle in the fleet does differently from a native one.
"""

from __future__ import annotations

import math

from behaviors.blackboard import Blackboard
from behaviors.helm import Decision
from fleetplan.geodesy import geodetic_to_ned
from fleetplan.mavlink.link import mav
from fleetplan.mavlink.mission_items import plan_mission
from fleetplan.mavlink.schedule import Schedule
from fleetplan.plan import Plan

LOOKAHEAD_S = 3.0       # lookahead along the leg, in seconds of travel (ArduPilot's L1-like tracking)
MIN_LOOKAHEAD_M = 3.0


def mission_targets(items, origin) -> list[tuple]:
    """(item, north, east, depth) per mission item in the plan frame; None for non-NAV items."""
    out = []
    for it in items:
        if it.command == mav.MAV_CMD_NAV_WAYPOINT and it.is_global:
            n, e, _ = geodetic_to_ned(it.lat, it.lon, origin)
            out.append((it, float(n), float(e), -float(it.z)))
        else:
            out.append((it, None, None, None))
    return out


class AutopilotGuidance:
    def __init__(self, plan: Plan, name: str, *, keep_schedule: bool = True, cruise_mps: float = 1.0,
                 command_period_s: float = 1.0, items=None) -> None:
        self.name = name
        self.bb = Blackboard(name)
        self.behaviors: list = []
        self.vehicle = plan.vehicle(name)
        self.origin = plan.origin
        self.items = plan_mission(plan, self.vehicle) if items is None else list(items)
        self.targets = mission_targets(self.items, plan.origin)
        self.schedule = Schedule.for_plan(plan, self.vehicle) if keep_schedule else None
        self.command_period_s = command_period_s
        self.seq = 1
        self.speed = cruise_mps
        self.keeper_speed: float | None = None
        self._next_keeper = -math.inf
        self._hold_until: float | None = None
        self._prev = None          # (north, east, depth) where the current leg starts
        self.iteration = 0

    def post(self, var: str, value) -> None:
        self.bb.post(var, value)

    def _decision(self, now, heading=None, speed=None, depth=None, allstop="clear") -> Decision:
        self.iteration += 1
        return Decision(now, self.iteration, heading, speed, depth, allstop)

    def _run_do_items(self) -> None:
        while self.seq < len(self.targets) and self.targets[self.seq][1] is None:
            it = self.targets[self.seq][0]
            if it.command == mav.MAV_CMD_DO_CHANGE_SPEED and it.params[1] > 0:
                self.speed = it.params[1]
            self.seq += 1

    def step(self, now: float) -> Decision:
        bb = self.bb
        bb.time_s = now
        if bb.get("DEPLOY") != "true":
            return self._decision(now, allstop="not deployed")
        if bb.get("MISSION") == "complete":
            return self._decision(now, allstop="mission complete")
        north, east, depth = bb.num("NAV_Y", 0.0), bb.num("NAV_X", 0.0), bb.num("NAV_DEPTH", 0.0)
        if self._prev is None:
            self._prev = (north, east, depth)
        self._run_do_items()
        if self.seq >= len(self.targets):
            bb.post("MISSION", "complete")
            return self._decision(now, allstop="mission complete")
        it, tn, te, td = self.targets[self.seq]
        if self._hold_until is not None:
            if now < self._hold_until:
                return self._decision(now, bb.num("NAV_HEADING", 0.0), 0.0, td)
            self._hold_until = None
            return self._advance(now, (tn, te, td))
        pn, pe, pd = self._prev
        ln, le, ld = tn - pn, te - pe, td - pd
        L = math.sqrt(ln * ln + le * le + ld * ld)
        u = ((north - pn) * ln + (east - pe) * le + (depth - pd) * ld) / (L * L) if L > 1e-6 else 1.0
        dist = math.sqrt((tn - north) ** 2 + (te - east) ** 2 + (td - depth) ** 2)
        radius = it.params[1] if it.params[1] > 0 else 1.0
        if dist <= radius or u >= 1.0:
            if it.params[0] > 0:
                self._hold_until = now + it.params[0]
                return self._decision(now, bb.num("NAV_HEADING", 0.0), 0.0, td)
            return self._advance(now, (tn, te, td))
        if self.schedule is not None and now >= self._next_keeper:
            self._next_keeper = now + self.command_period_s
            k = next((t[0].waypoint for t in self.targets[self.seq:] if t[0].waypoint is not None), None)
            cmd, _ = self.schedule.speed_command(now, north, east, depth, None if k is None else max(k - 1, 0))
            self.keeper_speed = cmd
        speed = self.keeper_speed if self.keeper_speed is not None else self.speed
        look = max(MIN_LOOKAHEAD_M, LOOKAHEAD_S * speed)
        s = min(max(u, 0.0) * L + look, L) / L if L > 1e-6 else 1.0
        an, ae, ad = pn + s * ln, pe + s * le, pd + s * ld
        course = math.degrees(math.atan2(ae - east, an - north)) % 360.0
        # the leg's own depth where the vehicle is along it: a straight glide, as ArduSub flies it
        depth_ref = pd + min(max(u, 0.0), 1.0) * ld if L > 1e-6 else td
        return self._decision(now, course, speed, max(0.0, depth_ref if abs(ld) > 0.01 else ad))

    def _advance(self, now: float, reached) -> Decision:
        self._prev = reached
        self.seq += 1
        self._run_do_items()
        if self.seq >= len(self.targets):
            self.bb.post("MISSION", "complete")
            return self._decision(now, allstop="mission complete")
        return self.step(now)
