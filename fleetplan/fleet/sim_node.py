"""The world as a Zenoh process (`fleetplan sim`): it owns the simulated clock.

    node = SimNode(plan, "alpha", listen=["tcp/127.0.0.1:7447"], seed=0, faults=[...], out=stage)
    summary = node.run()

Its session is a router listening on the endpoint named (the one listener of a dry run: agents
and dispatcher connect to it, and so can an operator's console). Lockstep, so results do not
depend on machine load: each tick one sample (`fleetplan/<fleet>/sim/steps`, `fleetplan.steps/1`,
see fleetplan.fleet.lockstep) reaches every live agent with, for each vehicle, all its readings
of the tick as the world's column blocks and the messages that reached it (`fleetplan.step/2`);
each agent answers for itself with its actuators (`fleetplan.act/1` on `.../sim/<name>/act`).
Commands act one control period after the readings they answer (`World.latency_s`, as in the
in-process run), so the world steps to the next tick while the agents compute, and waits for
every answer before stepping again. Every `sync_s` of sim time the dispatcher is asked too
(`fleetplan/<fleet>/dispatcher/tick`, with the ship's reports) — while the agents step, when
nothing it sends can arrive within the tick — and answers with the commands it sent, which
enter the link at that sim time.

The simulator is the ship's modem: commands published to a vehicle or the fleet are carried to
each vehicle through sim_stub's acoustic link model (TDMA slots, bytes per slot, loss with range,
sound-speed delay; the radio when both ends are at the surface), the compact frame when the
vehicle is submerged. Vehicles' reports to each other cross the same link. Faults: `lose` ends
the agent (the world stops the vehicle), `mute` cuts its link, `ship-late` is the ship's lateness.

MAVLink vehicles (`mavlink={"auv2": "udpin:127.0.0.1:14562"}`, `fleetplan sim --mavlink`) are
not in the agents' lockstep (no step/act): each speaks MAVLink on its own connection from this process
(fleetplan.mavlink.world_vehicle: heartbeat as a submarine, the mission protocol, telemetry)
and is flown in the world every tick by an autopilot's guidance over the mission uploaded to it,
with the native vehicle's filter and controllers. Its bridge (`fleetplan mavlink bridge --sim`)
is the dispatcher's agent for it and carries the commands over MAVLink, so the modem does not;
its reports still reach the native vehicles through the acoustic link. With MAVLink vehicles
the clock is published every tick (their bridges keep the schedule by it), each second of sim
time every bridge is brought level by a TIMESYNC handshake around a fresh position fix
(fleetplan.mavlink.world_vehicle.sync_all), and the clock is held at a vehicle's launch time
until its MISSION_START is in: so the MAVLink side is as deterministic in sim time as the rest.
A `lose` fault silences the vehicle: its bridge reports it lost when the heartbeats stop.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import zenoh

from fleetplan.bus import keys, messages
from fleetplan.bus.session import open_session
from fleetplan.fleet.faults import Fault, lose_time, muted, sim_overrides
from fleetplan.fleet.lockstep import decode_act, encode_steps, step_message
from fleetplan.fleet.retiming import retime_of_command
from fleetplan.fleet.wire import dumps, payload_bytes
from fleetplan.vehicle_io import REPORT_BYTES, Actuators, node_report_row

END_MARGIN_S = 300.0
STEP_TIMEOUT_S = 20.0
START_WAIT_S = 5.0          # a MAVLink vehicle's start, awaited at its launch time (wall s)


def _command_of(payload: str) -> str | None:
    try:
        doc = json.loads(payload)
    except ValueError:
        return None
    return doc.get("command") if isinstance(doc, dict) else None


def _tick_s(world) -> float:
    """The in-process dry run's tick (the agents' controller period, at least one dynamics step)."""
    from fleetplan.agent.agent import AgentConfig
    try:
        from fleetplan.dryrun import _tick
        return float(_tick(world, AgentConfig.for_vehicle(world.vehicle_params)))
    except ImportError:
        return float(world.dt)


def _preload_flush() -> None:
    """What the world's end-of-run processing imports (scipy.signal: ~2 s of CPU), imported
    while the agents load their missions rather than inside the run's timed lockstep."""
    try:
        import scipy.signal  # noqa: F401
    except ImportError:
        pass


class AgentRecord:
    """An agent's logs as its process returned them (what `write_run` reads of an agent)."""

    def __init__(self, doc: dict) -> None:
        from fleetplan.agent.agent import HELM_LOG_COLUMNS, NAV_LOG_COLUMNS

        self.name = doc.get("name")
        nav, helm = doc.get("nav") or {}, doc.get("helm") or {}
        self._nav = {c: np.asarray(nav.get(c, []), float) for c in NAV_LOG_COLUMNS}
        self._helm = {c: np.asarray(helm.get(c, []), float) for c in HELM_LOG_COLUMNS}
        self.events = [(float(t), str(e)) for t, e in doc.get("events", [])]
        self.filter = SimpleNamespace(stats=doc.get("filter", {}))
        self.done = bool(doc.get("done"))
        self.tally = doc.get("tally", {})
        self.retimed = doc.get("retimed", [])
        self.mission = doc.get("mission") or ""
        self.profile = doc.get("profile", {})

    def nav_table(self):
        return self._nav

    def helm_table(self):
        return self._helm


class SimNode:
    def __init__(self, plan, fleet: str, *, listen: list[str], seed: int = 0, faults: list[Fault] = (),
                 sim_config=None, config_file=None, out: Path | None = None, sync_s: float = 1.0,
                 tick_s: float | None = None, t_stop: float | None = None, log=None, picture: bool = False,
                 progress=None, mavlink: dict[str, str] | None = None) -> None:
        from fleetplan.dryrun import sim_config_for
        from sim_stub.config import load_sim_config
        from sim_stub.world import World

        self.plan, self.fleet, self.seed = plan, fleet, seed
        self.faults = list(faults)
        self.names = [v.name for v in plan.vehicles]
        cfg = load_sim_config(sim_config, sim_overrides(self.faults))
        self.world = World.from_plan(plan, sim_config_for(plan, cfg), seed)
        self.drivers = self.world.drivers()
        self.tick_s = tick_s or _tick_s(self.world)
        # MAVLink vehicles: flown in the world by their autopilot, on their own link; no lockstep
        self.mav_devices = dict(mavlink or {})
        self.native = [n for n in self.names if n not in self.mav_devices]
        self.mav: dict = {}
        self.clock = None
        self._deploy_seen = False
        self._start_held: set[str] = set()
        # UPDATEs (re-timings) the dispatcher sent each MAVLink vehicle, and their outcomes as
        # its bridge reported them: the clock waits for the re-upload (`_await_mavlink_updates`)
        self._mav_updates = {n: 0 for n in self.mav_devices}
        self._mav_outcomes = {n: 0 for n in self.mav_devices}
        t_last = max((v.waypoints[-1].t for v in plan.vehicles if v.waypoints), default=self.world.t)
        self.t_stop = t_last + END_MARGIN_S if t_stop is None else t_stop
        self.sync_s = sync_s
        self.out = Path(out) if out else None
        self.log = log or (lambda text: None)
        self.picture = picture
        self.progress = progress
        self.alive: set[str] = set()
        self.lost: dict[str, float] = {}
        self.cmd_queue: list[tuple[str, bytes]] = []
        self.relayed: set[str] = set()
        self.inbox: list[tuple[float, str, dict]] = []
        self.messages = {"sent": 0, "delivered": 0, "lost": 0, "commands_relayed": 0, "command_bytes": []}
        self.lock = threading.Lock()
        self.dispatch_report: dict = {}
        # the re-timings the dispatcher sent, as this modem carried them: complete when the
        # summary is written (the dispatcher's own account comes last, over the network)
        self.retimed: list[dict] = []
        if self.mav_devices:
            self._open_mavlink()    # listening before the router, so a bridge never finds it closed
        self.session = s = open_session(mode="router", listen=listen, config_file=config_file)
        self.clock_pub = s.declare_publisher(keys.sim_clock(fleet))
        # the lockstep (fleetplan.fleet.lockstep): one sample out per tick, one back per agent
        self._tick = 0
        self._acts: dict[str, dict] = {}
        self._awaiting: set[str] = set()
        self._acts_in = threading.Condition(threading.Lock())
        self.steps_pub = s.declare_publisher(keys.sim_steps(fleet), express=True,
                                             congestion_control=zenoh.CongestionControl.BLOCK)
        self._act_sub = s.declare_subscriber(f"{keys.PREFIX}/{fleet}/sim/*/act", self._on_act)
        self.ship_pub = s.declare_publisher(keys.ship_nav(fleet))
        self._decl = [s.declare_queryable(keys.sim(fleet, n, "config"), self._on_config) for n in self.native]
        self._decl += [s.declare_subscriber(keys.fleet_cmd(fleet), self._on_cmd),
                       s.declare_subscriber(keys.all_vehicles(fleet, "cmd"), self._on_cmd),
                       s.liveliness().declare_subscriber(keys.alive(fleet), self._on_alive, history=True)]
        self._decl += [s.declare_subscriber(keys.vehicle(fleet, n, "status"), self._on_mavlink_status)
                       for n in self.mav_devices]

    def _open_mavlink(self) -> None:
        from fleetplan.agent.agent import AgentConfig
        from fleetplan.agent.from_plan import make_agent
        from fleetplan.clock import SimClock
        from fleetplan.dryrun import site_declination_deg
        from fleetplan.mavlink.world_vehicle import WorldMavlinkVehicle

        plan, world = self.plan, self.world
        self.clock = SimClock(world.t)
        base = AgentConfig.for_vehicle(world.vehicle_params)
        declination = site_declination_deg(plan)
        for k, (n, device) in enumerate(sorted(self.mav_devices.items())):
            # deployed (helm and controllers running) from the start: the autopilot's guidance
            # holds the vehicle stopped until it is armed and started in AUTO over MAVLink
            def agent(helm, n=n):
                return make_agent(plan, n, helm, self.drivers[n], self.clock, base=base,
                                  sound_speed_mps=world.c_assumed, declination_deg=declination,
                                  deploy_time_s=None)
            try:
                self.mav[n] = WorldMavlinkVehicle(plan, n, device, agent=agent, clock=self.clock, system=1 + k,
                                                  log=self.log).start()
            except Exception as exc:     # a port in use, a bad connection string
                from fleetplan.errors import UserError
                self.close()
                raise UserError(f"cannot open MAVLink connection '{device}' for {n}: {exc}",
                                key="mavlink") from None
            self.log(f"sim: {n} is a MAVLink vehicle on {device} (system {1 + k})")

    # -- callbacks ------------------------------------------------------------------------
    def _on_config(self, query) -> None:
        doc = {"vehicle_params": self.world.vehicle_params, "sound_speed_mps": float(self.world.c_assumed)}
        query.reply(query.key_expr, json.dumps(doc, default=float).encode())

    def _on_cmd(self, sample) -> None:
        with self.lock:
            self.cmd_queue.append((str(sample.key_expr), payload_bytes(sample)))

    def _on_alive(self, sample) -> None:
        name = keys.name_from_key(str(sample.key_expr))
        with self.lock:
            if "DELETE" in str(sample.kind):
                self.alive.discard(name)
            else:
                self.alive.add(name)

    # -- the modem --------------------------------------------------------------------------
    def _relay(self, key: str, payload: bytes, now: float) -> None:
        """A command carried to its vehicles through the link model (unverified: the modem only carries)."""
        digest = hashlib.sha256(payload).hexdigest()
        if digest in self.relayed:
            return
        self.relayed.add(digest)
        name = keys.name_from_key(key)
        dsts = self.names if name is None else [name] if name in self.names else []
        acoustic = None
        try:
            doc = json.loads(payload)
            if isinstance(doc, dict) and isinstance(doc.get("acoustic"), str):
                acoustic = bytes.fromhex(doc["acoustic"])
        except (ValueError, UnicodeDecodeError):
            pass
        link = self.world.link
        for dst in dsts:
            if dst in self.lost or dst in self.mav or muted(self.faults, dst, now):
                continue
            submerged = self.world.position(dst, now)[2] >= 0.5
            if submerged and acoustic is not None:
                size, item = len(acoustic), {"kind": "cmd", "compact": acoustic.hex(), "key": key}
            else:
                size, item = len(payload), {"kind": "cmd", "payload": payload.decode("utf-8", "replace"),
                                            "key": key}
            self.messages["command_bytes"].append(size)
            when = link.send(size, "ship", dst, now)
            self.messages["commands_relayed"] += 1
            if when is None:
                self.messages["lost"] += 1
                continue
            self.inbox.append((when, dst, item))

    # -- the agents' lockstep -------------------------------------------------------------------
    def _publish(self, now: float, steps: dict[str, dict]) -> bool:
        """Publish one tick's steps (False: no agent to step); `_answers` collects the replies."""
        if not steps:
            return False
        with self._acts_in:
            self._tick += 1
            self._acts = {}
            self._awaiting = set(steps)
            tick = self._tick
        self.steps_pub.put(encode_steps(now, tick, steps))
        return True

    def _answers(self) -> dict[str, dict]:
        """Wait (no polling) until every agent stepped has answered, or STEP_TIMEOUT_S passes;
        the answers by vehicle (a missing one: that agent is gone)."""
        deadline = time.monotonic() + STEP_TIMEOUT_S
        with self._acts_in:
            while self._awaiting:
                left = deadline - time.monotonic()
                if left <= 0 or not self._acts_in.wait(left):
                    break
            self._awaiting = set()
            return dict(self._acts)

    def _on_act(self, sample) -> None:
        try:
            r = decode_act(payload_bytes(sample))
        except messages.BadMessage:
            return
        with self._acts_in:
            if r["tick"] != self._tick or r["vehicle"] not in self._awaiting:
                return              # a late answer to an earlier tick, or not asked for
            self._acts[r["vehicle"]] = r
            self._awaiting.discard(r["vehicle"])
            if not self._awaiting:
                self._acts_in.notify()

    # -- the dispatcher's lockstep ------------------------------------------------------------
    def _sync(self, now: float, ship_rows: list[dict], *, end: bool = False, timeout: float = STEP_TIMEOUT_S):
        return self._sync_end(self._sync_begin(now, ship_rows, end=end, timeout=timeout), now)

    def _pipelined_sync(self) -> bool:
        """Whether the dispatcher's tick may run while the agents step (see `run`): exactly
        equivalent when nothing it sends at t can arrive at t (the radio's latency and the
        modem's slot are both > 0), and without MAVLink vehicles (their start follows DEPLOY)."""
        return not self.mav and float(self.world.link.cfg.get("radio_latency_s", 0.0)) > 0.0

    def _sync_begin(self, now: float, ship_rows: list[dict], *, end: bool = False,
                    timeout: float = STEP_TIMEOUT_S):
        """The dispatcher's tick asked for (a query's reply handler; answered in `_sync_end`)."""
        req = {"schema": "fleetplan.clock/1", "t": now, "ship": ship_rows, "end": end,
               "lost": sorted(self.lost)}
        return self.session.get(keys.dispatcher(self.fleet, "tick"), payload=dumps(req), timeout=timeout)

    def _sync_end(self, handler, now: float):
        """The dispatcher's answer: the commands it sent enter the link at `now`."""
        got = None
        for reply in handler:
            if reply.ok is not None:
                try:
                    got = json.loads(reply.ok.payload.to_bytes())
                except ValueError:
                    got = None
        if got is None:
            return None
        for c in got.get("commands", []):
            if self.mav:
                self._count_mavlink_update(str(c["key"]), str(c["payload"]))
            if self.mav and not self._deploy_seen:
                self._deploy_seen = _command_of(str(c["payload"])) == "DEPLOY"
            rt = retime_of_command(str(c["payload"]))
            if rt is not None and rt not in self.retimed:
                self.retimed.append(rt)
            self._relay(str(c["key"]), str(c["payload"]).encode(), now)
        with self.lock:
            queued, self.cmd_queue = self.cmd_queue, []
        for key, payload in queued:         # anyone else's (an operator's, a rogue's)
            self._relay(key, payload, now)
        return got

    def _await_loss_seen(self, names: set[str], now: float, timeout_s: float = 3.0) -> None:
        """Hold the clock while the dispatcher learns of a loss: liveliness works in wall time
        (a token goes some milliseconds after its session), and sim time must not run on
        meanwhile, or the detection delay would depend on how fast the machine is."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = self._sync(now, [], timeout=2.0)
            if got is not None and set(names) <= set(got.get("lost", [])):
                return
            time.sleep(0.005)
        self.log(f"sim: the dispatcher did not report {', '.join(sorted(names))} lost within {timeout_s:g} s")

    def _count_mavlink_update(self, key: str, payload: str) -> None:
        if _command_of(payload) != "UPDATE":
            return
        name = keys.name_from_key(key)
        with self.lock:
            for n in self._mav_updates:
                if name is None or name == n:
                    self._mav_updates[n] += 1

    def _on_mavlink_status(self, sample) -> None:
        try:
            doc = json.loads(payload_bytes(sample))
        except ValueError:
            return
        if isinstance(doc, dict) and doc.get("command") == "UPDATE" and doc.get("name") in self._mav_outcomes:
            with self.lock:
                self._mav_outcomes[doc["name"]] += 1

    def _await_mavlink_updates(self, now: float, active: list[str], timeout_s: float = 15.0) -> None:
        """Hold the clock until every MAVLink vehicle's bridge has carried out the UPDATEs sent
        to it (a re-timing: the new mission uploaded, verified and resumed, in wall time), then
        bring the links level (`sync_all`), so the new mission starts at the same sim time in
        every run."""
        from fleetplan.mavlink.world_vehicle import sync_all

        def behind():
            with self.lock:
                return [n for n in self.mav if n in active and self._mav_outcomes[n] < self._mav_updates[n]]
        waiting = behind()
        if not waiting:
            return
        deadline = time.monotonic() + timeout_s
        while behind() and time.monotonic() < deadline:
            self.clock_pub.put(dumps({"schema": "fleetplan.clock/1", "t": now}))
            time.sleep(0.005)
        late = behind()
        if late:
            self.log(f"sim: no UPDATE outcome from {', '.join(late)}'s bridge within {timeout_s:g} s")
            with self.lock:
                for n in late:
                    self._mav_outcomes[n] = self._mav_updates[n]      # do not wait for it again
        sync_all([self.mav[n] for n in waiting if self.mav[n].world_fixes and self.mav[n].guidance.started])

    def _hold_for_start(self, n: str, now: float, timeout_s: float = START_WAIT_S) -> None:
        """Hold the clock at a MAVLink vehicle's launch time until its bridge has started it
        (MAV_CMD_MISSION_START, sent when the bridge sees the clock pass the plan's launch):
        the command travels in wall time, and sim time must not run on meanwhile, or the
        vehicle's start would lag by the machine's latency times the run's speed-up."""
        mv = self.mav[n]
        if (n in self._start_held or not self._deploy_seen or mv.start_acked
                or now < mv.guidance.vehicle.waypoints[0].t):
            return
        self._start_held.add(n)
        deadline = time.monotonic() + timeout_s
        while not mv.start_acked and time.monotonic() < deadline:
            self.clock_pub.put(dumps({"schema": "fleetplan.clock/1", "t": now}))
            time.sleep(0.005)
        if not mv.start_acked:
            self.log(f"sim: {n} (MAVLink) was not started within {timeout_s:g} s of its launch time")

    def _send_report(self, n: str, rep: dict | None, active: list[str], now: float) -> None:
        """A vehicle's nav report to the others, through the acoustic link model."""
        if rep is None:
            return
        link = self.world.link
        row = node_report_row(n, rep)
        for dst in active:
            if dst == n or dst in self.mav or muted(self.faults, dst, now):
                continue
            self.messages["sent"] += 1
            when = link.send(REPORT_BYTES, n, dst, now)
            if when is None:
                self.messages["lost"] += 1
                continue
            self.inbox.append((when, dst, {"kind": "reading", "stream": "node_report", "row": row}))

    def _ship_rows(self, t_a: float, t_b: float) -> list[dict]:
        """The ship's GPS reports in (t_a, t_b], as it publishes them on ship/nav."""
        rows = []
        for rep, _true in self.world.ship_log[-3:]:
            ts = np.asarray(rep["t"])
            for k in np.nonzero((ts > t_a) & (ts <= t_b))[0]:
                rows.append({"schema": "fleetplan.shipnav/1", "t": float(ts[k]),
                             "north": float(rep["north_m"][k]), "east": float(rep["east_m"][k]),
                             "heading_deg": float(rep["heading_deg"][k]), "speed": float(rep["speed_mps"][k])})
        return rows

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        """Every vehicle's agent alive and the dispatcher's missions acknowledged (then DEPLOY)."""
        deadline = time.monotonic() + timeout_s
        t0 = self.world.t
        while time.monotonic() < deadline:
            self.clock_pub.put(dumps({"schema": "fleetplan.clock/1", "t": t0}))
            with self.lock:
                everyone = self.alive >= set(self.names)
            if everyone:
                got = self._sync(t0, [], timeout=2.0)
                if got and got.get("ready"):
                    self.log(f"sim: fleet ready at t = {t0:.1f} s; deploying")
                    return
            time.sleep(0.1)
        with self.lock:
            missing = sorted(set(self.names) - self.alive)
        raise TimeoutError(f"the fleet was not ready within {timeout_s:g} s"
                           + (f" (no agent for {', '.join(missing)})" if missing else " (no dispatcher go)"))

    # -- the run ----------------------------------------------------------------------------
    def run(self, ready_timeout_s: float = 60.0) -> dict:
        from fleetplan.dryrun import DryRunResult
        from fleetplan.mavlink.world_vehicle import sync_all

        world, link = self.world, self.world.link
        _preload_flush()
        self.wait_ready(ready_timeout_s)
        for mv in self.mav.values():
            mv.world_fixes = True      # from now on, position fixes go out in the lockstep (`sync`)
        t_start = world.t
        frame = link.cfg["slot_s"] * len(link.nodes)
        next_report = {n: link.slot_start(n, world.t) for n in self.names}
        next_sync = world.t + self.sync_s
        last_ship_t = world.t
        lose_at = {n: lose_time(self.faults, n) for n in self.names}
        records: dict[str, AgentRecord] = {}
        active = list(self.names)
        done = {n: False for n in self.names}
        pending_sync = None
        finishing = False
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        prof = {"world_s": 0.0, "lockstep_s": 0.0, "encode_s": 0.0, "wait_s": 0.0, "ticks": 0, "mavlink_step_s": 0.0, "mavlink_sync_s": 0.0}
        # commands act one control period on (World.latency_s, as in fleetplan.dryrun): the world
        # steps to the next tick while the agents compute this one's
        world.latency_s = self.tick_s
        while world.t < self.t_stop - 1e-9 and active:
            now = world.t
            dying = set()
            for n in active:
                if lose_at[n] is not None and now >= lose_at[n]:
                    world.lose(n, lose_at[n])
                    dying.add(n)
            if self.mav:
                self.clock.advance_to(now)
                mav_sync = now >= next_sync - 1e-9
                # the bridges follow this clock: every tick
                self.clock_pub.put(dumps({"schema": "fleetplan.clock/1", "t": now}))
                for n in [n for n in active if n in self.mav]:
                    if n in dying:
                        self.mav[n].lose()            # its heartbeat stops: the bridge reports it lost
                        self.lost[n] = lose_at[n]
                        active.remove(n)
                        self.log(f"sim: {n} (MAVLink) lost at t = {lose_at[n]:.1f} s (fault)")
                        continue
                    self._hold_for_start(n, now)
                    mv = self.mav[n]
                    c = time.perf_counter()
                    mv.step()
                    done[n] = mv.done
                    prof["mavlink_step_s"] += time.perf_counter() - c
                syncing = [mv for n, mv in self.mav.items() if n in active and mav_sync and mv.world_fixes
                           and mv.guidance.started and not mv.done]
                if syncing:
                    c = time.perf_counter()
                    for mv, synced in zip(syncing, sync_all(syncing)):
                        if not synced:
                            # no answer: its fixes go out at the vehicle's own rate again, unsynchronised
                            mv.world_fixes = False
                            self.log(f"sim: {mv.name}'s bridge stopped answering TIMESYNC at t = {now:.1f} s; "
                                     "its vehicle runs on outside the lockstep")
                    prof["mavlink_sync_s"] += time.perf_counter() - c
            if now >= next_sync - 1e-9:
                rows = self._ship_rows(last_ship_t, now)
                last_ship_t = now
                for r in rows:
                    self.ship_pub.put(dumps(r))
                self.clock_pub.put(dumps({"schema": "fleetplan.clock/1", "t": now}))
                # the dispatcher works while the agents step (its commands, sent at `now`, can
                # reach no vehicle before the next tick): ~2 ms a second of sim time saved
                if self._pipelined_sync():
                    pending_sync = self._sync_begin(now, rows)
                else:
                    self._sync(now, rows)
                    if self.mav:
                        self._await_mavlink_updates(now, active)
                next_sync += self.sync_s
            lockstep = [n for n in active if n not in self.mav]
            due: dict[str, list] = {n: [] for n in lockstep}
            if self.inbox:
                keep = []
                for item in self.inbox:
                    if item[0] <= now and item[1] in due:
                        due[item[1]].append(item[2])
                        if item[2]["kind"] == "reading":
                            self.messages["delivered"] += 1
                    elif item[0] > now:
                        keep.append(item)
                self.inbox = keep
            want = {}
            for n in active:
                want[n] = now >= next_report[n]
                if want[n]:
                    next_report[n] = link.slot_start(n, now + 0.5 * frame)
            b = time.perf_counter()
            # the readings as the world's columns (World._take), as they are, taken before the
            # world steps on
            steps = {n: step_message(n, now, world._take(self.drivers[n].index), due[n], want_report=want[n],
                                     link=not muted(self.faults, n, now), die=n in dying)
                     for n in lockstep}
            e = time.perf_counter()
            prof["encode_s"] += e - b
            asked = self._publish(now, steps)
            a = time.perf_counter()
            world.step(self.tick_s)
            w = time.perf_counter()
            prof["world_s"] += w - a
            replies = self._answers() if asked else {}
            prof["wait_s"] += (a - e) + (time.perf_counter() - w)
            if pending_sync is not None:
                self._sync_end(pending_sync, now)
                pending_sync = None
            prof["lockstep_s"] += time.perf_counter() - b - (w - a)     # the world's step is world_s
            prof["ticks"] += 1
            for n in [n for n in self.mav if n in active and want[n] and not self.mav[n].done]:
                self._send_report(n, self.mav[n].agent.report(), active, now)
            for n in lockstep:
                r = replies.get(n)
                if n in dying:
                    self.lost[n] = lose_at[n]
                    active.remove(n)
                    if r is not None and "final" in r:
                        records[n] = AgentRecord(r["final"])
                    self.log(f"sim: {n} lost at t = {lose_at[n]:.1f} s (fault)")
                    continue
                if r is None:
                    # no answer within the timeout: the agent is gone; the world stops the vehicle
                    world.lose(n, now)
                    self.lost[n] = now
                    active.remove(n)
                    self.log(f"sim: {n}'s agent stopped answering at t = {now:.1f} s")
                    continue
                self.drivers[n].command(Actuators(r["rpm"], r["rudder_rad"], r["elevator_rad"]), now)
                done[n] = r["done"]
                if r["done"] or muted(self.faults, n, now):
                    continue
                self._send_report(n, r.get("report"), active, now)
            if dying:
                self._await_loss_seen(dying, now, timeout_s=10.0 if dying & set(self.mav) else 3.0)
            if self.progress is not None:
                self.progress.update(now - t_start, f"t = {now:7.0f} s")
            if finishing:
                break
            # as the in-process dry run (`fleetplan.dryrun._Flight`): one tick past the first at
            # which every mission is complete, so both end on the same tick
            finishing = bool(active) and all(done[n] for n in active)
        world.flush()
        wall_s = time.perf_counter() - wall0
        cpu_s = time.process_time() - cpu0
        # the dispatcher's account first: agents leaving after the run are not losses
        got = {}
        for _ in range(3):
            got = self._sync(world.t, [], end=True) or {}
            if "report" in got:
                break
        self.dispatch_report = got.get("report", {})
        for n in self.mav:
            records[n] = self.mav[n]
        for n in [n for n in active if n not in self.mav]:
            for reply in self.session.get(keys.sim(self.fleet, n, "finish"), timeout=STEP_TIMEOUT_S):
                if reply.ok is not None:
                    records[n] = AgentRecord(json.loads(reply.ok.payload.to_bytes()))
        for n in self.names:
            records.setdefault(n, AgentRecord({"name": n}))
        missions = {n: (f"// {n} is a MAVLink vehicle: no behaviours; its mission is mission.waypoints "
                        f"({len(self.mav[n].server.items)} items as uploaded, QGC WPL 110)\n"
                        if n in self.mav else records[n].mission) for n in self.names}
        result = DryRunResult(self.flown_plan(), world, records, missions,
                              seed=self.seed, t_start=t_start)
        result.wall_s, result.t_end, result.sim_s = wall_s, world.t, world.t - t_start
        # the simulator's own CPU time (the agents' is theirs, in their processes)
        result.cpu_s = cpu_s
        sizes = self.messages.pop("command_bytes")
        result.messages = dict(self.messages, command_bytes_max=max(sizes, default=0))
        result.profile = {"world_s": prof["world_s"], "lockstep_s": prof["lockstep_s"], "tick_s": self.tick_s,
                          "ticks": prof["ticks"]}
        if self.mav:
            result.profile.update(mavlink_step_s=prof["mavlink_step_s"], mavlink_sync_s=prof["mavlink_sync_s"])
        steps = [a.profile for a in records.values() if a.profile]
        result.profile["agents_step_s"] = sum(p.get("step_s", 0.0) for p in steps)
        for k in ("decode_s", "agent_s", "put_s", "step_cpu_s"):
            result.profile[f"agents_{k}"] = sum(p.get(k, 0.0) for p in steps)
        result.profile["encode_s"], result.profile["wait_s"] = prof["encode_s"], prof["wait_s"]
        self.result = result
        return self.write(result) if self.out is not None else {}

    def flown_plan(self):
        """The plan as flown: the dispatcher's re-timings replayed in order (each vehicle and
        the dispatcher computed the same from the same RETIME frames)."""
        from fleetplan.errors import UserError
        from fleetplan.fleet.retiming import apply_retime

        plan = self.plan
        for r in self.retimed:
            try:
                plan = apply_retime(plan, self.plan, t_now=float(r["t"]), pass_index=int(r["pass"]),
                                    delta_s=float(r["delta_s"]))
            except UserError:
                break
        return plan

    def write(self, result) -> dict:
        from fleetplan.dryrun import write_run

        summary = write_run(result, self.out, picture=self.picture)
        rep = self.dispatch_report
        summary["transport"] = "zenoh"
        summary["fleet"] = self.fleet
        summary["faults"] = [f.text() for f in self.faults]
        summary["lost"] = rep.get("lost", [{"vehicle": n, "t": t} for n, t in sorted(self.lost.items())])
        summary["retimed"] = list(self.retimed)
        rejected = {n: int(a.tally.get("rejected", 0)) for n, a in result.agents.items()}
        if self.mav:
            from fleetplan.mavlink.download import save_wpl
            summary["mavlink"] = {}
            for n, mv in self.mav.items():
                summary["mavlink"][n] = mv.record()
                summary.setdefault("vehicles", {}).setdefault(n, {})["source"] = "mavlink"
                if mv.server.items:
                    save_wpl(mv.server.items, self.out / "vehicles" / n / "mission.waypoints")
        summary["rejected_messages"] = rejected
        for n, a in result.agents.items():
            v = summary.setdefault("vehicles", {}).setdefault(n, {})
            v["rejected_messages"] = rejected[n]
            v["malformed_messages"] = int(a.tally.get("malformed", 0))
            v["rejection_reasons"] = a.tally.get("reasons", {})
            v["retimed"] = len(a.retimed)
            v["lost"] = n in self.lost
        (self.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        if rep:
            (self.out / "dispatch.json").write_text(json.dumps(rep, indent=1) + "\n")
        return summary

    def close(self) -> None:
        for mv in self.mav.values():
            mv.close()
        try:
            self.session.close()
        except Exception:
            pass
