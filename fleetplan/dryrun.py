"""The in-process dry run: a plan flown by one agent per vehicle against `sim_stub`, on a simulated clock.

    result = dry_run(plan, seed=0)               # or fly_course(course, interval_s=30.0, seed=0)
    write_run(result, stage_dir)                 # the run directory of CONTRACTS.md

One loop, faster than real time: the clock is set to the world's time, messages that have
arrived are handed to their agents, each agent takes its readings and runs whatever is due
(filter on every reading, helm at its rate, controllers at theirs), then the world advances one
tick (its dynamics step). The agents' commands act one control period after the readings they
answer (`World.latency_s`: a real vehicle's computation and actuation delay), so the world's
step to the next tick needs none of this tick's commands: with agents in a second process
(`workers=2`) the second process steps each tick while the first finishes the tick before and
steps its own agents and the world (`_Flight`), and the numbers stay those of one process. The
run ends one tick after every mission is complete. The agents see only `fleetplan.vehicle_io`
drivers and the clock.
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
from fleetplan.vehicle_io import REPORT_BYTES, SensorReading, node_report_row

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


# the first process's own round (the world's step, the link and the hand-over) costs about as
# much as this many agents' steps (bundled mission: 6 of 7 agents in the second process flew
# 1.03-1.06x faster than 5, measured alternately after the trims and the tick-ahead hand-over)
WORLD_COST_AGENTS = 4.0


def remote_agents(names: list[str], workers: int) -> list[str]:
    """The agents a second process steps (`workers` = 2): the later ones, enough that the
    first process's round (the world's step, the link, the hand-over and its own agents)
    takes about as long as the second's tick (each tick costs the longer of the two). Bundled
    mission: that round as much as WORLD_COST_AGENTS agents', so 6 of 7 agents go to the
    second; a fleet of five or fewer goes there whole."""
    if workers < 2 or len(names) < 2:
        return []
    k = min(len(names), int(math.floor((len(names) + WORLD_COST_AGENTS) / 2.0 + 0.5)))
    return list(names[len(names) - k:])


def _fly(result: DryRunResult, clock: SimClock, tick_s: float, t_stop: float, progress,
         workers: int | None = None) -> None:
    """The lockstep loop of the module doc (`_Flight`). `workers` = 2 steps the later agents in a
    second process (`fleetplan.agent.pool`), a tick ahead of the first's bookkeeping: the same
    numbers, on two cores."""
    from fleetplan.agent.pool import AgentPool

    world, agents = result.world, result.agents
    names = list(agents)
    workers = default_workers(len(names)) if workers is None else int(workers)
    remote = remote_agents(names, workers)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    worker: dict = {}
    pool = AgentPool(agents, remote) if remote else None
    flight = _Flight(result, clock, tick_s, pool)
    try:
        flight.fly(t_stop, progress)
        if pool is not None:
            back = pool.close()
            # what the run takes on two otherwise idle cores: each tick the longer of the
            # parent's round and the child's tick (CPU, load-independent; it leaves out the
            # wake-ups' latency: `worker` wait_s and child_idle_s show it)
            worker = {**pool.stats(), "critical_path_cpu_s": round(flight.critical_cpu_s, 3),
                      "ticks_waiting_for_reports": flight.waited}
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
    result.profile = {"world_s": flight.world_s, "agents_s": flight.agents_s, "tick_s": tick_s,
                      "agent_workers": 2 if remote else 1, "remote_agents": sorted(remote),
                      "worker": worker}


class _Flight:
    """The dry run's loop, one tick at a time, in one process or two with the same numbers.

    A tick at t: the last tick's reports go out over the link (`_close_tick`), messages due
    at t reach their agents, each agent steps, and the world steps on to the next tick (its
    commands act one control period on, `World.latency_s`, so the world's step needs none of
    this tick's). The run ends one tick after the first at which every mission is complete.

    With a second process (`pool`), its agents' tick t+1 is handed over as soon as the world
    has stepped to t+1, while this process still has tick t's reports to send and its own
    agents to step: the child never waits for that bookkeeping, and the parent takes the
    child's answer to tick t only at the start of tick t+1, when the world's next step needs
    its commands. What a remote agent could miss that way, a report of tick t arriving by
    t+1 (the radio at the surface, or TDMA slots shorter than a tick), is handed over before
    it steps (`AgentPool.add_inbox`): those ticks wait, the others overlap.
    """

    def __init__(self, result: DryRunResult, clock: SimClock, tick_s: float, pool) -> None:
        self.result, self.world, self.agents = result, result.world, result.agents
        self.clock, self.tick_s, self.pool = clock, tick_s, pool
        self.names = list(self.agents)
        self.link = self.world.link
        self.frame = self.link.cfg["slot_s"] * len(self.link.nodes)
        self.next_report = {n: self.link.slot_start(n, self.world.t) for n in self.names}
        self.inbox: list[tuple[float, str, SensorReading]] = []    # (arrives, to, message) in order sent
        self.done = {n: self.agents[n].done for n in self.names}
        self.reports: dict = {}           # the last tick's reports, of those due
        self.remote = list(pool.remote) if pool is not None else []
        self.rpos = {n: k for k, n in enumerate(self.remote)}
        self.rindex = [self.world.names.index(n) for n in self.remote]
        self.rdrivers = [self.agents[n].driver for n in self.remote]
        self.local = [self.agents[n] for n in self.names if n not in self.rpos]
        self.more = False                 # the tick in the child's hands waits for `add_inbox`
        self.waited = 0                   # ticks the child had to wait for the last one's reports
        self.world_s = self.agents_s = self.critical_cpu_s = 0.0

    def fly(self, t_stop: float, progress) -> None:
        world, pool, clock = self.world, self.pool, self.clock
        world.latency_s = self.tick_s
        if world.t >= t_stop - 1e-9:
            return
        due = self._due_reports(world.t)
        if pool is not None:
            self._hand_over(world.t, due, None)
        prev = None             # the tick flown last: (its time, its due reports)
        last = False
        perf, cpu = time.perf_counter, time.process_time
        c_round = cpu()
        while True:
            now = world.t
            clock.advance_to(now)
            if prev is not None:
                a = perf()
                self._close_tick(prev, now)
                if pool is not None:
                    c = cpu()
                    self.critical_cpu_s += max(c - c_round, pool.last_tick_cpu_s)
                    c_round = c
                self.agents_s += perf() - a
                last = all(self.done.values())      # every mission complete: one tick more
            self._deliver(now)
            a = perf()
            for ag in self.local:
                ag.step()
                name = ag.name
                self.done[name] = ag.done
                if name in due:
                    self.reports[name] = ag.report()
            b = perf()
            world.step(self.tick_s)
            self.world_s += perf() - b
            self.agents_s += b - a
            prev = (now, due)
            if progress is not None:
                progress.update(now - self.result.t_start, f"t = {now:7.0f} s")
            if last or world.t >= t_stop - 1e-9:
                break
            due = self._due_reports(world.t)
            if pool is not None:
                self._hand_over(world.t, due, prev)
        a = perf()
        self._close_tick(prev, None)
        if pool is not None:
            self.critical_cpu_s += max(cpu() - c_round, pool.last_tick_cpu_s)
        self.agents_s += perf() - a

    def _due_reports(self, t: float) -> frozenset:
        """The vehicles whose nav report is due at tick t (each then waits for its next slot)."""
        due = []
        for src in self.names:
            if t >= self.next_report[src]:
                self.next_report[src] = self.link.slot_start(src, t + 0.5 * self.frame)
                due.append(src)
        return frozenset(due)

    def _hand_over(self, t: float, due: frozenset, prev) -> None:
        """The child's tick at t: its agents' readings, the messages due to them, their due
        reports; `more` when a report of the tick before (`prev`, not yet sent) may reach one of
        them by t."""
        inbox = self._take_remote(t)
        # the link's own bound on the reports of `prev` (sent at the start of the next round)
        self.more = prev is not None and self.link.may_arrive_by(prev[1], self.rpos, prev[0], t)
        self.waited += self.more
        self.pool.start_tick(t, [self.world._take(i) for i in self.rindex], inbox,
                             {self.rpos[n] for n in due if n in self.rpos}, self.more)

    def _close_tick(self, prev, now: float | None) -> None:
        """The end of the tick at prev[0]: the child's answers (its commands act from that tick
        plus the latency), then every report of the tick, in the vehicles' order."""
        t, due = prev
        if self.pool is not None:
            replies = self.pool.finish_tick()
            for n, drv, (commands, is_done, rep) in zip(self.remote, self.rdrivers, replies):
                for act in commands:
                    drv.command(act, t)
                self.done[n] = is_done
                if n in due:
                    self.reports[n] = rep
        sent = self._send_reports(t, due)
        if self.pool is None or now is None:
            return
        if self.more:
            self.more = False
            self.pool.add_inbox(self._take_remote(now))
        elif any(when <= now and dst in self.rpos for when, dst, _ in sent):
            raise RuntimeError(f"dry run: a report of t = {t:.3f} s reached a remote agent by "
                               f"t = {now:.3f} s unannounced (faster than AcousticLink.may_arrive_by allows)")

    def _send_reports(self, t: float, due: frozenset) -> list:
        msgs, link, names, done, inbox = self.result.messages, self.link, self.names, self.done, self.inbox
        sent = []
        at: dict = {}          # the vehicles' true positions at t, each looked up once (`link.send`'s)
        for src in names:
            if src not in due:
                continue
            rep = self.reports.pop(src, None)
            if rep is None or done[src]:
                continue
            if not at:
                at = {n: self.world.position(n, t) for n in names}
            row = node_report_row(src, rep)
            for dst in names:
                if dst == src:
                    continue
                msgs["sent"] += 1
                when = link.deliver(REPORT_BYTES, src, dst, t, at[src], at[dst])
                if when is None:
                    msgs["lost"] += 1
                    continue
                item = (when, dst, SensorReading("node_report", row))
                inbox.append(item)
                sent.append(item)
        return sent

    def _take_remote(self, t: float) -> list | None:
        """The messages due by t to the child's agents, out of the inbox: [(position, [messages])]."""
        if not self.inbox or not self.rpos:
            return None
        out: dict[str, list] = {}
        keep = []
        for item in self.inbox:
            if item[0] <= t and item[1] in self.rpos:
                out.setdefault(item[1], []).append(item[2])
            else:
                keep.append(item)
        if not out:
            return None
        self.inbox = keep
        self.result.messages["delivered"] += sum(len(v) for v in out.values())
        return [(self.rpos[n], v) for n, v in out.items()]

    def _deliver(self, now: float) -> None:
        """Messages due by now to this process's agents (the child's were handed over)."""
        inbox = self.inbox
        if not inbox:
            return
        due = [m for m in inbox if m[0] <= now]
        if not due:
            return
        self.inbox = [m for m in inbox if m[0] > now]
        msgs = self.result.messages
        for _, dst, reading in due:
            if dst in self.rpos:
                raise RuntimeError(f"dry run: a message to {dst} (a remote agent) was not handed over")
            self.agents[dst].receive(reading)
            msgs["delivered"] += 1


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
