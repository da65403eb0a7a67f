"""The in-process dry run: a plan flown by one agent per vehicle against `sim_stub`, on a simulated clock.

    result = dry_run(plan, seed=0)               # or fly_course(course, interval_s=30.0, seed=0)
    write_run(result, stage_dir)                 # the run directory of CONTRACTS.md

One loop, faster than real time: the clock is set to the world's time, messages that have
arrived are handed to their agents, each agent takes its readings and runs whatever is due
(filter on every reading, helm at its rate, controllers at theirs), then the world advances one
tick (its dynamics step). The agents' commands act one control period after the readings they
answer (`World.latency_s`: a real vehicle's computation and actuation delay), so the world's
step to the next tick needs none of this tick's commands: with agents in a second process
(`workers=2`) it runs while they compute, and the numbers stay those of one process. The
agents see only `fleetplan.vehicle_io` drivers and the clock.
Vehicles' nav reports to each other go through sim_stub's acoustic link model (TDMA slots,
loss with range, sound-speed delay): a report reaches a neighbour late or not at all. The
ship's reports and the transponders reach the vehicles the same way, inside the world.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fleetplan.agent.agent import Agent, AgentConfig
from fleetplan.agent.from_plan import make_agent, mission_staging
from fleetplan.agent.mission import MissionOptions, mission_helm
from fleetplan.clock import SimClock
from fleetplan.geomag import declination_deg
from fleetplan.nav.onboard import OnboardConfig
from fleetplan.plan import Plan, VehiclePlan, Waypoint
from fleetplan.track import LocalTrack
from fleetplan.vehicle_io import SensorReading

REPORT_BYTES = 32          # one nav report: name, t, position, depth, heading, speed, mode
END_MARGIN_S = 300.0       # fly this long past the last planned time before giving up


@dataclass
class DryRunResult:
    plan: Plan
    world: object                      # sim_stub.world.World
    agents: dict[str, Agent]
    missions: dict[str, str]           # vehicle -> its .bhv text
    sim_s: float = 0.0
    wall_s: float = 0.0
    cpu_s: float = 0.0                 # CPU time of the flight, agent process included (the machine may be shared)
    t_start: float = 0.0
    t_end: float = 0.0
    seed: int = 0
    messages: dict = field(default_factory=lambda: {"sent": 0, "delivered": 0, "lost": 0})
    kind: str = "plan"                 # "plan" or "course"
    course: object = None
    profile: dict = field(default_factory=dict)


def site_declination_deg(plan: Plan) -> float:
    """The site's declination as a vehicle would be told it: from the geomagnetic model at the
    plan's origin and epoch (not from the simulator's Earth field)."""
    return float(declination_deg(plan.origin.lat, plan.origin.lon, plan.epoch))


def range_beacons(plan: Plan) -> list[dict]:
    """The plan's fixed bottom transponders (its `range` table), for the simulator's config."""
    rng = plan.extra.get("range") or {}
    out = []
    for tp in rng.get("transponders", []) if isinstance(rng, dict) else []:
        if "north" in tp and "east" in tp:
            out.append({"id": str(tp["id"]), "north_m": float(tp["north"]), "east_m": float(tp["east"]),
                        "depth_m": float(tp.get("depth_m", tp.get("depth", 0.0)))})
    return out


def sim_config_for(plan: Plan, config: dict | str | Path | None = None) -> dict:
    from sim_stub.config import load_sim_config

    if isinstance(config, dict):
        cfg = config
    else:
        cfg = load_sim_config(config)
    beacons = range_beacons(plan)
    if beacons and not cfg["ranging"]["beacons"]:
        cfg = {**cfg, "ranging": {**cfg["ranging"], "beacons": beacons}}
    return cfg


def dry_run(plan: Plan, *, seed: int = 0, sim_config: dict | str | Path | None = None,
            vehicle: str | Path | dict | None = None, agent_config: AgentConfig | None = None,
            mission: MissionOptions | None = None, tick_s: float | None = None, progress=None,
            t_stop: float | None = None, workers: int | None = None) -> DryRunResult:
    """Fly `plan` in sim_stub with one agent per vehicle (see the module doc). `workers`:
    processes the agents are stepped in (default `default_workers`; the same results)."""
    from sim_stub.world import World

    cfg = sim_config_for(plan, sim_config)
    world = World.from_plan(plan, cfg, seed, vehicle=vehicle)
    clock = SimClock(world.t)
    drivers = world.drivers()
    base = agent_config or AgentConfig.for_vehicle(world.vehicle_params)
    agents, missions = {}, {}
    declination = site_declination_deg(plan)
    for vp in plan.vehicles:
        helm, text = mission_helm(plan, vp.name, mission or MissionOptions())
        agents[vp.name] = make_agent(plan, vp.name, helm, drivers[vp.name], clock, base=base,
                                     sound_speed_mps=world.c_assumed, declination_deg=declination,
                                     deploy_time_s=vp.waypoints[0].t if vp.waypoints else world.t,
                                     staging=mission_staging(plan, vp.name, helm))
        missions[vp.name] = text
    t_last = max((vp.waypoints[-1].t for vp in plan.vehicles if vp.waypoints), default=world.t)
    t_stop = t_last + END_MARGIN_S if t_stop is None else t_stop
    result = DryRunResult(plan, world, agents, missions, seed=seed, t_start=world.t)
    _fly(result, clock, tick_s or _tick(world, base), t_stop, progress, workers)
    return result


def _tick(world, cfg: AgentConfig) -> float:
    """The loop's tick: the controllers' period (the world carries the remainder of its fixed
    dynamics steps over to the next tick, so it stays on schedule), never under one step."""
    return max(float(world.dt), 1.0 / cfg.control_hz)


WORKERS_ENV = "FLEETPLAN_AGENT_WORKERS"     # 1 or 2: overrides `default_workers` (e.g. for `fleetplan dryrun`)


def default_workers(n_agents: int) -> int:
    """Processes to step the agents in by default: $FLEETPLAN_AGENT_WORKERS if set, else two
    on two or more cores unless the last minute's load average is over twice their number,
    else one. The results are the same either way (`workers`); only the wall time differs.
    With commands acting one control period on (`World.latency_s`), the world's step runs in
    the first process while the second steps its agents: on this project's 2-core machine two
    processes flew the bundled mission 1.4-1.7x faster than one at load 1-2.6, still 1.59x at
    6.6, and lost at 7-9 (the second process's wake-ups, 8 a simulated second, wait for a core).
    `python tests/bench/bench_dryrun.py --speed-only --repeat 3` measures both."""
    env = os.environ.get(WORKERS_ENV, "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            from fleetplan.errors import UserError
            raise UserError(f"{WORKERS_ENV} must be a whole number of processes (1 or 2), not {env!r}",
                            key=WORKERS_ENV) from None
    cores, load = _cores_and_load()
    return 2 if n_agents >= 2 and cores >= 2 and load < 2.0 * cores else 1


def _cores_and_load() -> tuple[int, float]:
    """This process's cores and the last minute's load average (inf where it is unknown)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("inf")
    return cores, load


WORLD_COST_AGENTS = 3.0   # the world's step costs about as much as this many agents' (bundled mission)


def remote_agents(names: list[str], workers: int) -> list[str]:
    """The agents a second process steps (`workers` = 2): the later ones, enough that the
    first process's share, the world's step and its own agents, takes about as long as the
    second's (each tick costs the longer of the two plus the hand-over). Bundled mission: the
    world's step as much as WORLD_COST_AGENTS agents', so 5 of 7 agents go to the second."""
    if workers < 2 or len(names) < 2:
        return []
    k = min(len(names), int(math.floor((len(names) + WORLD_COST_AGENTS) / 2.0 + 0.5)))
    return list(names[len(names) - k:])


def _fly(result: DryRunResult, clock: SimClock, tick_s: float, t_stop: float, progress,
         workers: int | None = None) -> None:
    """The lockstep loop of the module doc. `workers` = 2 steps about half the agents in a
    second process (`fleetplan.agent.pool`), in lockstep: the same numbers, on two cores."""
    from fleetplan.agent.pool import AgentPool

    world, agents = result.world, result.agents
    names = list(agents)
    link = world.link
    frame = link.cfg["slot_s"] * len(link.nodes)
    next_report = {n: link.slot_start(n, world.t) for n in names}
    inbox: list[tuple[float, str, SensorReading]] = []
    workers = default_workers(len(names)) if workers is None else int(workers)
    remote = set(remote_agents(names, workers))
    index = {n: world.names.index(n) for n in remote}
    order = [agents[n] for n in names if n not in remote]
    done = {n: agents[n].done for n in names}
    reports: dict = {}
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    t_sim = t_agents = 0.0
    worker: dict = {}
    crit = {"local_s": 0.0, "overlap_s": 0.0}
    pool = AgentPool(agents, sorted(remote, key=names.index)) if remote else None
    try:
        t_sim, t_agents = _fly_loop(result, clock, tick_s, t_stop, progress, pool, remote, index, order,
                                    done, reports, next_report, inbox, frame, crit)
        if pool is not None:
            back = pool.close()
            cpu_parent = time.process_time() - cpu0
            # what the run takes on two otherwise idle cores: the parent's CPU with each tick's
            # agent phase counted as the longer of the two processes' (load-independent; it
            # leaves out the wake-ups' latency: `worker` send_s, wait_s, child_idle_s show it)
            worker = {**pool.stats(), "local_agents_cpu_s": round(crit["local_s"], 3),
                      "critical_path_cpu_s": round(cpu_parent - crit["local_s"] + crit["overlap_s"], 3)}
            pool = None
            for n, ag in back.items():
                ag.driver, ag.clock = agents[n].driver, clock
            result.agents = {n: back.get(n, agents[n]) for n in names}
    finally:
        if pool is not None:
            pool.terminate()
    world.flush()
    clock.advance_to(world.t)      # the loop ends with the world's step past the agents' last tick
    result.wall_s = time.perf_counter() - wall0
    result.t_end = world.t
    result.sim_s = world.t - result.t_start
    # both processes' CPU: x_real_time_cpu stays "simulated seconds per CPU second spent"
    result.cpu_s = time.process_time() - cpu0 + worker.get("cpu_s", 0.0)
    result.profile = {"world_s": t_sim, "agents_s": t_agents, "tick_s": tick_s,
                      "agent_workers": 2 if remote else 1, "remote_agents": sorted(remote),
                      "worker": worker}


def _fly_loop(result, clock, tick_s, t_stop, progress, pool, remote, index, order, done, reports,
              next_report, inbox, frame, crit) -> tuple[float, float]:
    world, agents = result.world, result.agents
    names = list(agents)
    link = world.link
    msgs = result.messages
    t_sim = t_agents = 0.0
    rnames = pool.remote if pool is not None else []      # the child's agents, by position
    rindex = [index[n] for n in rnames]
    rpos = {n: k for k, n in enumerate(rnames)}
    rdrivers = [agents[n].driver for n in rnames]
    world.latency_s = tick_s
    while world.t < t_stop - 1e-9:
        now = world.t
        clock.advance_to(now)
        remote_inbox: dict = {}
        if inbox:
            due = [m for m in inbox if m[0] <= now]
            if due:
                inbox[:] = [m for m in inbox if m[0] > now]
                for _, dst, reading in due:
                    if dst in remote:
                        remote_inbox.setdefault(dst, []).append(reading)
                    else:
                        agents[dst].receive(reading)
                    msgs["delivered"] += 1
        a = time.perf_counter()
        if pool is not None:
            pool.start_tick(now, [world._take(i) for i in rindex],
                            [(rpos[n], r) for n, r in remote_inbox.items()] if remote_inbox else None,
                            {k for k, n in enumerate(rnames) if now >= next_report[n]})
        c_local = time.process_time() if pool is not None else 0.0
        for ag in order:
            ag.step()
            done[ag.name] = ag.done
        b = time.perf_counter()
        # the agents' commands act one control period on (`World.latency_s`): the world's step
        # to the next tick needs none of them, so it runs while the second process steps its
        # agents (the same numbers as one process, where it runs after them)
        world.step(tick_s)
        c = time.perf_counter()
        t_sim += c - b
        if pool is not None:
            c_local = time.process_time() - c_local
            replies = pool.finish_tick()
            crit["local_s"] += c_local
            crit["overlap_s"] += max(c_local, pool.last_tick_cpu_s)
            for n, drv, (commands, is_done, rep) in zip(rnames, rdrivers, replies):
                for act in commands:
                    drv.command(act, now)
                done[n] = is_done
                reports[n] = rep
        t_agents += (b - a) + (time.perf_counter() - c)
        all_done = all(done.values())
        for src in names:
            if now < next_report[src]:
                continue
            next_report[src] = link.slot_start(src, now + 0.5 * frame)
            rep = reports.pop(src, None) if src in remote else agents[src].report()
            if rep is None or done[src]:
                continue
            row = {"t": rep["t"], "name": src, "north_m": rep["north"], "east_m": rep["east"],
                   "depth_m": rep["depth"], "heading_deg": rep["heading_deg"], "speed_mps": rep["speed"]}
            for dst in names:
                if dst == src:
                    continue
                msgs["sent"] += 1
                when = link.send(REPORT_BYTES, src, dst, now)
                if when is None:
                    msgs["lost"] += 1
                    continue
                inbox.append((when, dst, SensorReading("node_report", row)))
        if progress is not None:
            progress.update(now - result.t_start, f"t = {now:7.0f} s")
        if all_done:
            break
    return t_sim, t_agents


# -- the paper's navigation course -------------------------------------------------------------------
def course_plan(course, laps: int = 1, run_in_m: float = 30.0, surface_s: float = 20.0) -> Plan:
    """A one-vehicle plan of a `fleetplan.course/1` course: on the surface at the run-in point
    for `surface_s` (a GPS fix, as the paper's vehicle had), then the course `laps` times at
    its depth and speed; legs are `measure` (the track keeping is judged on them)."""
    from fleetplan.geodesy import ned_to_geodetic

    pts = course.waypoints()
    h0 = math.radians(course.legs[0][1])
    run_in = (pts[0][0] - run_in_m * math.cos(h0), pts[0][1] - run_in_m * math.sin(h0))
    path = list(pts) * laps      # as the paper's vehicle flew it: lap after lap
    v = course.speed_mps
    wps = []

    def add(t, n, e, d, speed, leg):
        lat, lon = ned_to_geodetic(n, e, course.origin)
        wps.append(Waypoint(t, n, e, d, float(lat), float(lon), speed, leg))

    add(0.0, run_in[0], run_in[1], 0.0, 0.0, "transit")
    t = surface_s
    add(t, run_in[0], run_in[1], 0.0, v, "transit")
    t += run_in_m / v
    prev = path[0]
    for i, p in enumerate(path):
        if i:
            t += math.hypot(p[0] - prev[0], p[1] - prev[1]) / v
        add(t, p[0], p[1], course.depth_m, v if i < len(path) - 1 else 0.0,
            "measure" if i < len(path) - 1 else "recover")
        prev = p
    empty = LocalTrack(t=np.zeros(0), north=np.zeros(0), east=np.zeros(0), heading_deg=np.zeros(0))
    return Plan(epoch=course.epoch, origin=course.origin, ship_track=empty, passes=(),
                vehicles=(VehiclePlan("auv1", tuple(wps)),), grid=(),
                summary={"duration_s": t, "course": course.name, "laps": laps},
                survey={"course": course.name}, extra={"course": {
                    "name": course.name, "lookahead_m": course.lookahead_m,
                    "transponders": [{"id": tp.id, "north_m": tp.north_m, "east_m": tp.east_m,
                                      "depth_m": tp.depth_m} for tp in course.transponders]}})


def course_bhv(plan: Plan, lookahead_m: float) -> str:
    """The course's mission: hold on the surface, then one Waypoint behaviour round the course."""
    vp = plan.vehicles[0]
    w = vp.waypoints
    t_dive = w[1].t
    pts = ":".join(f"{p.east:.2f},{p.north:.2f}" for p in w[2:])
    depth = max(p.depth for p in w)
    return "\n".join([
        f"// {plan.summary.get('course', 'course')}: a waypoint course at constant depth among fixed transponders",
        "initialize DEPLOY = false", "initialize MISSION = pending", "initialize DIVE = false", "",
        "Behavior = BHV_ConstantSpeed", "{", "  name = hold_on_surface", "  pwt = 100",
        "  condition = DEPLOY = true", f"  duration = {t_dive - w[0].t:.1f}", "  speed = 0",
        "  duration_idle_decay = false", "  endflag = DIVE = true", "}", "",
        "Behavior = BHV_ConstantHeading", "{", "  name = hold_heading", "  pwt = 100",
        "  condition = DEPLOY = true", f"  duration = {t_dive - w[0].t:.1f}",
        f"  heading = {math.degrees(math.atan2(w[2].east - w[0].east, w[2].north - w[0].north)) % 360:.1f}",
        "}", "",
        "Behavior = BHV_ConstantDepth", "{", "  name = hold_depth0", "  pwt = 100",
        "  condition = DEPLOY = true", "  condition = DIVE != true", "  depth = 0", "  duration = no-time-limit", "}", "",
        "Behavior = BHV_Waypoint", "{", "  name = course", "  pwt = 100",
        "  condition = DEPLOY = true", "  condition = DIVE = true", "  endflag = MISSION = complete",
        f"  points = {pts}", f"  speed = {w[1].speed:.2f}", "  capture_radius = 2", "  slip_radius = 4",
        "  capture_line = true", f"  lead = {lookahead_m:g}", "  repeat = 0", "}", "",
        "Behavior = BHV_ConstantDepth", "{", "  name = course_depth", "  pwt = 100",
        "  condition = DEPLOY = true", "  condition = DIVE = true", f"  depth = {depth:g}",
        "  duration = no-time-limit", "}", ""])


def fly_course(course, *, interval_s: float = 30.0, seed: int = 0, laps: int = 1,
               sim_overrides: dict | None = None, agent_config: AgentConfig | None = None,
               progress=None) -> DryRunResult:
    """Fly a navigation course (the paper's Bayview range) with ranges every `interval_s`."""
    from behaviors import Domain, load_helm, parse_bhv
    from sim_stub.config import load_sim_config
    from sim_stub.world import World

    plan = course_plan(course, laps)
    overrides = {"ranging": {"interval_s": float(interval_s), "beacons": [
        {"id": tp.id, "north_m": tp.north_m, "east_m": tp.east_m, "depth_m": tp.depth_m}
        for tp in course.transponders]},
        "site": {"lat": course.origin.lat, "lon": course.origin.lon}}
    for table, values in (sim_overrides or {}).items():
        overrides[table] = {**overrides.get(table, {}), **values}
    cfg = load_sim_config(None, overrides)
    w0, w2 = plan.vehicles[0].waypoints[0], plan.vehicles[0].waypoints[2]
    hdg = math.degrees(math.atan2(w2.east - w0.east, w2.north - w0.north)) % 360.0
    world = World.single(origin=course.origin, epoch=course.epoch, config=cfg, seed=seed,
                         north_m=w0.north, east_m=w0.east, depth_m=0.0, heading_deg=hdg)
    clock = SimClock(world.t)
    text = course_bhv(plan, course.lookahead_m)
    helm = load_helm(parse_bhv(text, path="<course mission>"),
                     domain=Domain(max_speed_mps=3.0, max_depth_m=50.0, optional=frozenset()), ownship="auv1")
    base = agent_config or AgentConfig.for_vehicle(world.vehicle_params)
    nav = OnboardConfig(declination_deg=declination_deg(course.origin.lat, course.origin.lon, course.epoch),
                        sound_speed_mps=float(world.c_assumed), initial_north_m=w0.north,
                        initial_east_m=w0.east)
    agent = Agent("auv1", helm, world.drivers()["auv1"], clock, nav=nav,
                  config=replace(base, deploy_time_s=0.0), origin=course.origin)
    result = DryRunResult(plan, world, {"auv1": agent}, {"auv1": text}, seed=seed, t_start=world.t,
                          kind="course", course=course)
    t_stop = plan.vehicles[0].waypoints[-1].t + END_MARGIN_S
    _fly(result, clock, _tick(world, base), t_stop, progress)
    return result


# -- the run directory --------------------------------------------------------------------------------
def _blank_nan(table: dict) -> dict:
    """Columns with undecided values (NaN: no decision, an all-stop) as text with empty cells."""
    out = {}
    for k, v in table.items():
        a = np.asarray(v, float)
        out[k] = a if np.isfinite(a).all() else ["" if not np.isfinite(x) else f"{x:.6f}" for x in a]
    return out


def write_run(result: DryRunResult, run_dir: str | Path, *, picture: bool = True) -> dict:
    """Everything of the run directory (CONTRACTS.md) into `run_dir` (pass a staging directory:
    see `fleetplan.outdir.staged_output`). Returns the summary."""
    import json

    from fleetplan.csvio import write_csv
    from fleetplan.plan import write_plan
    from fleetplan.run_summary import summarise

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    world = result.world
    write_plan(run_dir / "plan.json", result.plan)
    world.write_run(run_dir)
    # a navigation course has no ship: no ship.csv (readers then note it and carry on)
    for name, agent in result.agents.items():
        vdir = run_dir / "vehicles" / name
        nav = agent.nav_table()
        write_csv(vdir / "nav.csv", nav, comment=f"on-board estimate of {name}'s agent, in the loop")
        write_csv(vdir / "helm.csv", _blank_nan(agent.helm_table()),
                  comment="helm decisions: course_deg (helm), heading_cmd_deg (after current compensation)")
        (vdir / "mission.bhv").write_text(result.missions[name])
        events = {"events": [{"t": t, "event": e} for t, e in agent.events],
                  "filter": dict(agent.filter.stats), "done": agent.done}
        (vdir / "agent.json").write_text(json.dumps(events, indent=1) + "\n")
    summary = summarise(result)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if picture:
        from fleetplan.run_picture import draw_run
        draw_run(result, summary, run_dir / "run.png")
    return summary
