"""An in-process dry run of a mixed fleet: some vehicles native (the agent's helm and mission),
some MAVLink (the autopilot's guidance over its uploaded mission, fleetplan.mavlink.autopilot),
all in sim_stub's world with the same dynamics, sensors, current and navigation filter.

    result = mixed_dry_run(plan, mavlink={"auv2", "auv4"}, seed=0)
    summary = fleetplan.run_summary.summarise(result)       # coverage etc., as the dry run's

It mirrors fleetplan.dryrun.dry_run's set-up and uses its loop (`_fly`), so the only
difference between the two runs is the guidance of the MAVLink vehicles. The MAVLink protocol
itself (upload, telemetry, commands) is not in this loop: the live processes exercise it
(`fleetplan mavlink bridge`, tests/test_mavlink_dispatch.py).
"""

from __future__ import annotations

from fleetplan.plan import Plan


def mixed_dry_run(plan: Plan, mavlink, *, seed: int = 0, keep_schedule: bool = True, sim_config=None,
                  t_stop: float | None = None, progress=None):
    from fleetplan.agent.agent import AgentConfig
    from fleetplan.agent.from_plan import make_agent, mission_staging
    from fleetplan.agent.mission import MissionOptions, mission_helm
    from fleetplan.clock import SimClock
    from fleetplan.dryrun import END_MARGIN_S, DryRunResult, _fly, _tick, sim_config_for, site_declination_deg
    from fleetplan.mavlink.autopilot import AutopilotGuidance
    from sim_stub.world import World

    mavlink = set(mavlink)
    unknown = mavlink - {v.name for v in plan.vehicles}
    if unknown:
        raise ValueError(f"not in the plan: {', '.join(sorted(unknown))}")
    cfg = sim_config_for(plan, sim_config)
    world = World.from_plan(plan, cfg, seed)
    clock = SimClock(world.t)
    drivers = world.drivers()
    base = AgentConfig.for_vehicle(world.vehicle_params)
    agents, missions = {}, {}
    declination = site_declination_deg(plan)
    for vp in plan.vehicles:
        if vp.name in mavlink:
            helm, staging = AutopilotGuidance(plan, vp.name, keep_schedule=keep_schedule), None
            missions[vp.name] = (f"// {vp.name} is a MAVLink vehicle: no behaviours; its mission is "
                                 f"mission.waypoints ({len(helm.items)} items, QGC WPL 110)\n")
        else:
            helm, text = mission_helm(plan, vp.name, MissionOptions())
            staging = mission_staging(plan, vp.name, helm)
            missions[vp.name] = text
        agents[vp.name] = make_agent(plan, vp.name, helm, drivers[vp.name], clock, base=base,
                                     sound_speed_mps=world.c_assumed, declination_deg=declination,
                                     deploy_time_s=vp.waypoints[0].t if vp.waypoints else world.t,
                                     staging=staging)
    t_last = max((vp.waypoints[-1].t for vp in plan.vehicles if vp.waypoints), default=world.t)
    result = DryRunResult(plan, world, agents, missions, seed=seed, t_start=world.t)
    _fly(result, clock, _tick(world, base), t_last + END_MARGIN_S if t_stop is None else t_stop, progress)
    return result


def write_mixed_run(result, run_dir, *, picture: bool = True) -> dict:
    """The dry run's run directory (fleetplan.dryrun.write_run), plus each MAVLink vehicle's
    mission as `vehicles/<name>/mission.waypoints`; returns the summary."""
    from pathlib import Path

    from fleetplan.dryrun import write_run
    from fleetplan.mavlink.autopilot import AutopilotGuidance
    from fleetplan.mavlink.download import save_wpl

    summary = write_run(result, run_dir, picture=picture)
    for name, agent in result.agents.items():
        if isinstance(agent.helm, AutopilotGuidance):
            save_wpl(agent.helm.items, Path(run_dir) / "vehicles" / name / "mission.waypoints")
    return summary
