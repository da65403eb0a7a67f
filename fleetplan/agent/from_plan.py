"""A vehicle's agent as a plan fits it out: the one set-up that the in-process dry run, the Zenoh
agent process and the simulator's MAVLink vehicles share, so that their runs cannot drift apart.

    agent = make_agent(plan, "auv1", helm, driver, clock, base=AgentConfig.for_vehicle(params),
                       sound_speed_mps=1500.0, declination_deg=-14.2, deploy_time_s=t0,
                       staging=mission_staging(plan, "auv1", helm))

What the vehicle knows comes in as arguments: its modem's sound speed and the site's declination
(the dry run takes it from the geomagnetic model, a vehicle from its mission), never from the
simulator's truth.
"""

from __future__ import annotations

from dataclasses import replace

from fleetplan.agent.agent import Agent, AgentConfig
from fleetplan.agent.mission import LegStaging, loiter_deadlines
from fleetplan.nav.onboard import OnboardConfig
from fleetplan.plan import Plan


def ship_transponders(plan: Plan) -> tuple[tuple[str, float, float, float], ...]:
    """The ship's transponders as (id, x_m forward, y_m starboard, z_m down) in the ship's frame."""
    return tuple((str(tp["id"]), float(tp["x"]), float(tp["y"]), float(tp.get("z", 2.0)))
                 for tp in plan.ship.get("transponders", ()))


def nav_config(plan: Plan, name: str, *, sound_speed_mps: float, declination_deg: float) -> OnboardConfig:
    """The on-board filter's start: the vehicle's launch point, the site's declination and its
    modem's sound speed.

    The ship's transponders reach the filter as `beacons` readings (the link delivers their
    positions from each ship report), so the filter is not also given their ship-frame offsets:
    fed both, each report would enter twice at one time stamp, and the filter's transponder
    track holds a duplicated time as a standstill instead of extrapolating it. A vehicle whose
    link carries only the ship's pose places them itself (`AgentConfig.ship_transponders`)."""
    w0 = plan.vehicle(name).waypoints[0]
    return OnboardConfig(declination_deg=float(declination_deg), sound_speed_mps=float(sound_speed_mps),
                         initial_north_m=w0.north, initial_east_m=w0.east)


def mission_staging(plan: Plan, name: str, helm) -> LegStaging:
    """The helm's leg staging for a plan's mission, with its loiters' hand-over deadlines."""
    return LegStaging(helm, deadlines=loiter_deadlines(plan, name))


def make_agent(plan: Plan, name: str, helm, driver, clock, *, base: AgentConfig, sound_speed_mps: float,
               declination_deg: float, deploy_time_s: float | None, staging: LegStaging | None = None) -> Agent:
    """The agent of vehicle `name` flying `helm` through `driver` on `clock`. `deploy_time_s`:
    when the helm and controllers start (None: at once; inf: on the dispatcher's DEPLOY)."""
    config = replace(base, deploy_time_s=deploy_time_s, ship_transponders=ship_transponders(plan))
    return Agent(name, helm, driver, clock, config=config, origin=plan.origin, staging=staging,
                 nav=nav_config(plan, name, sound_speed_mps=sound_speed_mps, declination_deg=declination_deg))
