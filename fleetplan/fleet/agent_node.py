"""A vehicle agent as a Zenoh process (`fleetplan agent`).

    node = AgentNode("auv1", "alpha", key, connect=["tcp/127.0.0.1:7447"], sim=True, out=run_dir)
    node.run()            # until told to finish (dry run) or interrupted

- declares its liveliness token `fleetplan/<fleet>/alive/<name>`;
- receives its mission through the queryable `.../vehicle/<name>/mission` and answers with an
  acknowledgement (`fleetplan.ack/1`, signed by the vehicle);
- verifies every mission and command with the fleet key: unauthenticated, forged, stale,
  replayed, other-fleet and not-from-its-dispatcher messages are rejected, counted and logged;
- publishes `nav` (1 Hz of its clock) and `status` (every 10 s, and on change), answers status queries;
- in a dry run (`sim=True`) it drives no hardware: the simulator's lockstep request
  `.../sim/<name>/step` brings the tick's sensor readings and the messages that reached the
  vehicle (through the simulator's acoustic link model), and the reply carries its actuators.
  Commands then arrive only that way (a submerged vehicle hears only the modem). Live, commands
  arrive on `.../vehicle/<name>/cmd` and the fleet-wide `cmd` directly.

It never listens: it connects to the endpoints it is given.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Rejected, Signer, Verifier
from fleetplan.bus.session import open_session
from fleetplan.clock import SimClock
from fleetplan.fleet import compact
from fleetplan.fleet.retiming import apply_retime
from fleetplan.fleet.wire import Tally, dumps, payload_bytes, plan_from_dict
from fleetplan.vehicle_io import Actuators, SensorReading

NAV_PERIOD_S = 1.0
STATUS_PERIOD_S = 10.0
DISPATCHER = "dispatcher"


class QueueDriver:
    """The vehicle as the simulator presents it over Zenoh: readings in, actuators out."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.pending: list[SensorReading] = []
        self.last = Actuators()

    def read(self) -> list[SensorReading]:
        out, self.pending = self.pending, []
        return out

    def command(self, actuators: Actuators) -> None:
        self.last = actuators


def cut_plan(plan, name: str, t: float):
    """`plan` with vehicle `name`'s waypoints before t replaced by its planned point at t, so
    its mission starts with the leg in progress, from where the vehicle should be now."""
    from fleetplan.timing.retime import _interp_wp

    vp = plan.vehicle(name)
    wps = vp.waypoints
    k = max((i for i in range(len(wps) - 1) if wps[i].t <= t), default=None)
    if k is None:
        return None if not wps or t >= wps[-1].t else plan
    here = _interp_wp(wps[k], wps[k + 1], t) if wps[k].t < t else wps[k]
    rest = (here,) + tuple(w for w in wps[k + 1:] if w.t > t + 1e-6)
    if len(rest) < 2:
        return None
    vehicles = tuple(replace(v, waypoints=rest) if v.name == name else v for v in plan.vehicles)
    return replace(plan, vehicles=vehicles)


def staging_for(plan, name: str, helm):
    """The helm's leg staging as the in-process dry run sets it up (with the loiters' hand-over
    deadlines where the mission module has them)."""
    from fleetplan.agent import mission as m

    if hasattr(m, "loiter_deadlines"):
        try:
            return m.LegStaging(helm, deadlines=m.loiter_deadlines(plan, name))
        except TypeError:
            pass
    return m.LegStaging(helm)


def mission_declination_deg(msg: dict, plan) -> float:
    """The site's declination as the (signed) mission states it; the geomagnetic model only
    for a mission without it (IGRF through ppigrf pulls in pandas: ~0.4 s of a vehicle's CPU)."""
    d = msg.get("declination_deg")
    if isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d) and -180.0 <= d <= 180.0:
        return float(d)
    if d is not None:
        raise messages.BadMessage("fleetplan.mission/1: 'declination_deg' must be degrees in [-180, 180]")
    from fleetplan.geomag import declination_deg
    return float(declination_deg(plan.origin.lat, plan.origin.lon, plan.epoch))


def nav_config_for(plan, vehicle, sound_speed_mps: float, declination: float):
    """The onboard filter's configuration as `fleetplan.dryrun.nav_config` gives it, with the
    declination supplied (the dry-run module imports the geomagnetic model and its pandas)."""
    from fleetplan.nav.onboard import OnboardConfig

    w0 = vehicle.waypoints[0]
    return OnboardConfig(declination_deg=declination, sound_speed_mps=float(sound_speed_mps),
                         initial_north_m=w0.north, initial_east_m=w0.east)


def ship_transponders_of(plan) -> tuple[tuple[str, float, float, float], ...]:
    """As `fleetplan.dryrun.ship_transponders` (kept in step: the in-process dry run uses that)."""
    return tuple((str(tp["id"]), float(tp["x"]), float(tp["y"]), float(tp.get("z", 2.0)))
                 for tp in plan.ship.get("transponders", ()))


def preload() -> None:
    """Import what loading a mission needs, at start-up, so the first mission's acknowledgement
    does not wait on imports (~0.1 s on a loaded core)."""
    import behaviors  # noqa: F401
    import fleetplan.agent.agent  # noqa: F401
    import fleetplan.agent.mission  # noqa: F401
    import fleetplan.nav.onboard  # noqa: F401
    import fleetplan.plan  # noqa: F401


def helm_from_text(plan, name: str, text: str):
    """The helm of a delivered `.bhv` text, with the limits `mission_helm` gives it."""
    from behaviors import Domain, load_helm, parse_bhv

    vp = plan.vehicle(name)
    fleet = plan.survey.get("fleet", {}) if isinstance(plan.survey, dict) else {}
    speeds = fleet.get("speed_mps") or [0.5, 1.5, 2.0]
    vmax = max(3.0, float(speeds[-1]) + 0.5)
    dmax = max(20.0, 2 * max((w.depth for w in vp.waypoints), default=0.0))
    return load_helm(parse_bhv(text, path=f"<{name} mission>"),
                     domain=Domain(max_speed_mps=vmax, max_depth_m=dmax, optional=frozenset()), ownship=name)


class AgentNode:
    def __init__(self, name: str, fleet: str, key: bytes, *, connect: list[str], mode: str = "client",
                 config_file=None, sim: bool = False, dispatcher: str = DISPATCHER, out: Path | None = None,
                 log=None, clock=None) -> None:
        keys.check_name("vehicle", name)
        keys.check_name("fleet", fleet)
        self.name, self.fleet, self.key, self.sim = name, fleet, key, sim
        self.dispatcher = dispatcher
        self.out = Path(out) if out else None
        self.log = log or (lambda text: None)
        self.verifier = Verifier(key, fleet, max_age_s=60.0)
        self.signer = Signer(key, fleet, name)
        self.tally = Tally()
        self.lock = threading.RLock()
        self.agent = None
        self.plan = self.plan0 = None
        self.plan_id = None
        self.mission_text = None
        self.index = None
        self.state = "waiting"           # waiting, ready, deployed, hold, aborted, done
        self.clock = SimClock(0.0)
        self.live_clock = clock          # live: None (the wall clock against the plan's epoch)
        self.sim_t = None
        self.vehicle_params = None
        self.sound_speed = None
        self.retimed: list[dict] = []
        self.pending_swap = None
        self.prof = {"steps": 0, "step_s": 0.0}
        self.mission_plan = None
        self._legs = None
        self.node_events: list[tuple[float, str]] = []
        self.finished = threading.Event()
        self._next_nav = -math.inf
        self._next_status = -math.inf
        self._scratch = Path(tempfile.mkdtemp(prefix=f"fleetplan-{name}-"))
        preload()   # before any mission comes; not the geomagnetic model (the mission carries it)
        self.session = open_session(mode=mode, connect=connect, config_file=config_file)
        s = self.session
        if sim:
            # the simulated vehicle's make-up (its model file, its modem's sound speed) before
            # anything is offered: a mission is never refused for want of it
            self._fetch_sim_config()
        self.nav_pub = s.declare_publisher(keys.vehicle(fleet, name, "nav"))
        self.status_pub = s.declare_publisher(keys.vehicle(fleet, name, "status"))
        self._decl = [s.declare_queryable(keys.vehicle(fleet, name, "mission"), self._on_mission),
                      s.declare_queryable(keys.vehicle(fleet, name, "status"), self._on_status_query)]
        if sim:
            self._decl += [s.declare_queryable(keys.sim(fleet, name, "step"), self._on_step),
                           s.declare_queryable(keys.sim(fleet, name, "finish"), self._on_finish),
                           s.declare_subscriber(keys.sim_clock(fleet), self._on_clock)]
        else:
            self._decl += [s.declare_subscriber(keys.vehicle(fleet, name, "cmd"), self._on_cmd_sample),
                           s.declare_subscriber(keys.fleet_cmd(fleet), self._on_cmd_sample)]
        self.token = s.liveliness().declare_token(keys.alive(fleet, name))

    # -- time -----------------------------------------------------------------------------
    def now(self, epoch_text: str | None = None) -> float:
        if self.sim:
            return self.clock.now() if self.sim_t is None else self.sim_t
        if self.live_clock is not None:
            return self.live_clock.now()
        from fleetplan.plan import parse_epoch
        epoch = epoch_text or (self.mission_plan.epoch.isoformat() if self.mission_plan else None)
        if epoch is None:
            return time.time()
        return time.time() - parse_epoch(str(epoch)).timestamp()

    def _on_clock(self, sample) -> None:
        try:
            msg = json.loads(payload_bytes(sample))
            messages.validate(msg, expect="fleetplan.clock/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, None)
            return
        with self.lock:
            if self.agent is None or self.state in ("waiting", "ready"):
                self.sim_t = float(msg["t"])

    # -- the mission ----------------------------------------------------------------------
    def _on_mission(self, query) -> None:
        payload = payload_bytes(query)
        ok, reason, plan_id = False, "", ""
        try:
            raw = json.loads(payload) if payload else None
            epoch = raw.get("epoch") if isinstance(raw, dict) else None
            with self.lock:
                now = self.now(epoch if isinstance(epoch, str) else None)
                msg = self.verifier.verify(payload, now, senders={self.dispatcher})
                messages.validate(msg, expect="fleetplan.mission/1")
                plan_id = msg["plan_id"]
                if msg["vehicle"] != self.name:
                    raise Rejected(f"mission for '{msg['vehicle']}', not this vehicle")
                if self.state not in ("waiting", "ready"):
                    raise Rejected(f"mission refused: vehicle is {self.state}")
                self._load(msg)
                ok = True
        except Rejected as exc:
            reason = exc.reason
            self._reject(reason, query.key_expr)
        except (ValueError, messages.BadMessage) as exc:
            reason = f"malformed: {exc}"
            self.tally.add("malformed", str(exc), query.key_expr, self.now())
            self.log(f"{self.name}: malformed mission dropped: {exc}")
        except Exception as exc:     # a mission that does not load (helm error): refused, not a crash
            reason = f"mission does not load: {exc}"
            self.log(f"{self.name}: {reason}")
        ack = {"schema": "fleetplan.ack/1", "vehicle": self.name, "plan_id": str(plan_id), "ok": ok,
               "reason": reason, "state": self.state}
        query.reply(query.key_expr, self.signer.sign(ack, t=self.now()))
        if ok:
            self.log(f"{self.name}: mission {plan_id} loaded and acknowledged")
            self._publish_status(force=True)

    def _load(self, msg: dict) -> None:
        from fleetplan.agent.agent import Agent, AgentConfig

        if "plan" not in msg or not isinstance(msg["plan"], dict):
            raise messages.BadMessage("fleetplan.mission/1: 'plan' (the plan flown) is needed")
        plan = plan_from_dict(msg["plan"], self._scratch)
        names = [v.name for v in plan.vehicles]
        if self.name not in names:
            raise Rejected(f"the plan has no vehicle '{self.name}'")
        declination = mission_declination_deg(msg, plan)
        helm = helm_from_text(plan, self.name, msg["bhv"])
        if self.sim:
            self._fetch_sim_config()
            world = SimpleNamespace(c_assumed=self.sound_speed)
            params = self.vehicle_params
        else:
            world = SimpleNamespace(c_assumed=float(msg.get("sound_speed_mps", 1500.0)))
            params = msg.get("vehicle_params") or {}
        base = AgentConfig.for_vehicle(params)
        vp = plan.vehicle(self.name)
        # launch waits for the dispatcher's DEPLOY (a synchronised start), then keeps the plan's time
        acfg = replace(base, deploy_time_s=math.inf)
        try:      # as the in-process dry run configures it (the ship's transponders, for ranging)
            acfg = replace(acfg, ship_transponders=ship_transponders_of(plan))
        except TypeError:
            pass
        self.agent = Agent(self.name, helm, QueueDriver(self.name), self.clock,
                           nav=nav_config_for(plan, vp, world.c_assumed, declination),
                           config=acfg, origin=plan.origin, staging=staging_for(plan, self.name, helm))
        # the whole plan (for re-timing aboard) comes next, checked against this digest
        self.plan = self.plan0 = None
        self.plan_sha = str(msg.get("plan_sha256", ""))
        self.mission_plan = plan
        self._legs = None
        self.plan_id = msg["plan_id"]
        self.mission_text = msg["bhv"]
        self.index = names.index(self.name)
        self.state = "ready"

    def fetch_plan(self, timeout_s: float = 5.0) -> bool:
        """The whole plan from the dispatcher, accepted only if it matches the signed digest."""
        import hashlib

        if self.plan0 is not None or not self.plan_sha or self.agent is None:
            return self.plan0 is not None
        for reply in self.session.get(keys.dispatcher(self.fleet, "plan"), timeout=timeout_s):
            if reply.ok is None:
                continue
            data = reply.ok.payload.to_bytes()
            if hashlib.sha256(data).hexdigest() != self.plan_sha:
                self._reject("plan does not match the mission's digest", keys.dispatcher(self.fleet, "plan"))
                continue
            plan = plan_from_dict(json.loads(data), self._scratch / "full")
            with self.lock:
                self.plan = self.plan0 = plan
            return True
        return False

    def _fetch_sim_config(self) -> None:
        if self.vehicle_params is not None:
            return
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            for reply in self.session.get(keys.sim(self.fleet, self.name, "config"), timeout=2.0):
                if reply.ok is not None:
                    doc = json.loads(reply.ok.payload.to_bytes())
                    self.vehicle_params = doc["vehicle_params"]
                    self.sound_speed = float(doc["sound_speed_mps"])
                    return
            time.sleep(0.1)
        raise Rejected("no simulator answered the vehicle configuration query")

    # -- commands -------------------------------------------------------------------------
    def _reject(self, reason: str, key) -> None:
        self.tally.add("rejected", reason, key, self.now())
        self.log(f"{self.name}: rejected message on {key}: {reason}")

    def _on_cmd_sample(self, sample) -> None:
        with self.lock:
            self.command_bytes(payload_bytes(sample), str(sample.key_expr))

    def command_bytes(self, payload: bytes, key: str, *, compact_frame: bytes | None = None) -> None:
        """One command as it arrived (JSON, or a compact frame from the acoustic link)."""
        now = self.now()
        try:
            if compact_frame is not None:
                c = compact.decode(compact_frame, self.key, self.fleet, self.dispatcher, now,
                                   self.verifier.last_seq, seen=getattr(self.verifier, "_seen", None))
                if c["target"] not in (compact.ALL, self.index):
                    return            # for another vehicle: not ours, not an error
                self.apply(c["command"], c["t"], pass_index=c.get("pass_index"), delta_s=c.get("delta_s"))
                return
            msg = self.verifier.verify(payload, now, senders={self.dispatcher})
            messages.validate(msg, expect="fleetplan.cmd/1")
            if msg["vehicle"] not in ("*", self.name):
                return
            up = msg["updates"]
            rt = up.get("retime") if isinstance(up, dict) else None
            if msg["command"] == "UPDATE" and isinstance(rt, dict):
                self.apply("RETIME", float(rt["t_now"]), pass_index=int(rt["pass"]), delta_s=float(rt["delta_s"]))
            else:
                self.apply(msg["command"], float(msg["auth"]["t"]), updates=up)
        except Rejected as exc:
            self._reject(exc.reason, key)
        except (messages.BadMessage, KeyError, TypeError, ValueError) as exc:
            self.tally.add("malformed", str(exc), key, now)
            self.log(f"{self.name}: malformed command dropped: {exc}")

    def apply(self, command: str, t: float, *, updates: dict | None = None, pass_index=None, delta_s=None) -> None:
        ag = self.agent
        now = self.now()
        self.node_events.append((now, f"command {command}"))
        if ag is None:
            return
        helm = ag.helm
        if command == "DEPLOY" and self.state == "ready":
            t0 = self.mission_plan.vehicle(self.name).waypoints[0].t
            ag.cfg = replace(ag.cfg, deploy_time_s=max(t0, now))
            self.state = "deployed"
        elif command == "HOLD" and self.state == "deployed":
            helm.post("DEPLOY", "false")
            self.state = "hold"
        elif command == "RESUME" and self.state == "hold":
            helm.post("DEPLOY", "true")
            self.state = "deployed"
        elif command == "ABORT":
            helm.post("DEPLOY", "false")
            helm.post("MISSION", "aborted")
            self.state = "aborted"
        elif command == "RETURN" and self.state in ("deployed", "hold"):
            from fleetplan.agent.mission import legs_of
            legs = legs_of(self.mission_plan.vehicle(self.name))
            if legs:
                helm.post("LEG", float(legs[-1].index))
                helm.post("DEPLOY", "true")
                self.state = "deployed"
        elif command == "RETIME":
            self._retime(float(t), int(pass_index), float(delta_s))
        elif command == "UPDATE" and updates:
            for target, value in updates.items():
                b = next((x for x in helm.behaviors if x.name == target), None)
                if b is None and ag.staging is not None:
                    b = next((x for xs in ag.staging.waiting.values() for x in xs if x.name == target), None)
                if b is not None:
                    for pair in str(value).split("#"):
                        p, _, v = pair.partition("=")
                        if p.strip():
                            b.set_param(p.strip().lower(), v.strip())
                    b.on_set_param_complete()
                else:
                    helm.post(str(target), value)
        self._publish_status(force=True)

    def _retime(self, t_now: float, pass_index: int, delta_s: float) -> None:
        """Re-time the plan as the dispatcher did; fly the new legs from here on."""
        from fleetplan.errors import UserError

        if self.plan0 is None:
            self.node_events.append((self.now(), "re-timing missed: the whole plan has not arrived"))
            return
        try:
            new = apply_retime(self.plan, self.plan0, t_now=t_now, pass_index=pass_index, delta_s=delta_s)
        except UserError as exc:
            self.node_events.append((self.now(), f"re-timing refused: {exc}"))
            return
        self.plan = new
        self.pending_swap = {"pass": pass_index, "delta_s": delta_s, "t_now": t_now}
        self._maybe_swap()

    def _current_leg(self):
        from fleetplan.agent.mission import legs_of
        leg = self.agent.helm.bb.num("LEG")
        legs = self._legs if self._legs is not None else legs_of(self.mission_plan.vehicle(self.name))
        self._legs = legs
        return next((lg for lg in legs if leg is not None and lg.index == int(leg)), None)

    def _maybe_swap(self) -> None:
        """Take the re-timed plan into the helm, unless a lane is being run (the re-timing
        leaves every lane before pass k as it was; the new legs start after it)."""
        from fleetplan.agent.mission import mission_bhv

        if self.pending_swap is None or self.agent is None:
            return
        cur = self._current_leg()
        if cur is not None and cur.kind == "lane":
            return
        t = self.now()
        flown = cut_plan(self.plan, self.name, t)
        if flown is None:
            self.pending_swap = None
            return
        text = mission_bhv(flown, self.name)
        helm = helm_from_text(flown, self.name, text)
        ag = self.agent
        old = ag.helm
        # what the vehicle has learnt carries over: contacts and the flags its mission raised
        for var, value in old.bb.items():
            if var not in ("LEG", "MISSION") and not var.startswith("DESIRED_"):
                helm.bb.post(var, value)
        helm.bb.contacts.update(old.bb.contacts)
        helm.post("LEG", 1.0)
        helm.post("DEPLOY", "true" if self.state == "deployed" else "false")
        ag.helm = helm
        ag.staging = staging_for(flown, self.name, helm)
        ag._ship_posted_t = None
        self.mission_plan, self._legs = flown, None
        self.mission_text = text
        rec = dict(self.pending_swap, t=t)
        self.retimed.append(rec)
        self.pending_swap = None
        self.node_events.append((t, f"re-timed: pass {rec['pass']} gate {rec['delta_s']:+.1f} s; "
                                    f"new legs from t = {t:.1f} s"))

    # -- the lockstep with the simulator ----------------------------------------------------
    def _on_step(self, query) -> None:
        try:
            msg = json.loads(payload_bytes(query))
            if isinstance(msg, dict) and msg.get("schema") == "fleetplan.steps/1":
                messages.validate(msg, expect="fleetplan.steps/1")
                msg = msg["steps"].get(self.name)
                if msg is None:
                    return              # this tick is not for this vehicle (lost, or not in the run)
            messages.validate(msg, expect="fleetplan.step/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), query.key_expr, self.now())
            query.reply_err(str(exc).encode())
            return
        a = time.perf_counter()
        with self.lock:
            reply = self.step(msg)
        data = dumps(reply)
        self.prof["steps"] += 1
        self.prof["step_s"] += time.perf_counter() - a
        query.reply(query.key_expr, data)
        if msg.get("die"):
            # lost: the process ends here, as a vehicle's computer would, without a goodbye
            threading.Timer(0.05, os._exit, (0,)).start()

    def step(self, msg: dict) -> dict:
        t = float(msg["t"])
        self.clock.advance_to(max(t, self.clock.now()))
        self.sim_t = t
        ag = self.agent
        out = {"schema": "fleetplan.act/1", "vehicle": self.name, "t": t, "rpm": 0.0, "rudder_rad": 0.0,
               "elevator_rad": 0.0, "done": False}
        if ag is None:
            return out
        for item in msg["inbox"]:
            kind = item.get("kind") if isinstance(item, dict) else None
            if kind == "reading":
                ag.receive(SensorReading(str(item["stream"]), dict(item["row"])))
            elif kind == "cmd":
                frame = bytes.fromhex(item["compact"]) if item.get("compact") else None
                self.command_bytes(str(item.get("payload", "")).encode(), str(item.get("key", "acoustic")),
                                   compact_frame=frame)
            else:
                self.tally.add("malformed", f"unknown inbox item {kind!r}", "sim", t)
        ag.driver.pending = [SensorReading(str(s), r) for s, r in msg["readings"]]
        if self.pending_swap is not None:
            self._maybe_swap()
        a = ag.step()
        if ag.done and self.state == "deployed":
            self.state = "done"
        out.update(rpm=float(a.rpm), rudder_rad=float(a.rudder_rad), elevator_rad=float(a.elevator_rad),
                   done=bool(ag.done or self.state == "aborted"))
        if msg.get("want_report"):
            rep = ag.report()
            out["report"] = rep
        if msg.get("link", True):
            self._publish_nav(t)
            self._publish_status()
        if msg.get("die"):
            out["final"] = self.final()
        return out

    # -- reports --------------------------------------------------------------------------
    def _publish_nav(self, t: float) -> None:
        if t < self._next_nav:
            return
        self._next_nav = t + NAV_PERIOD_S
        rep = self.agent.report() if self.agent is not None else None
        if rep is None:
            return
        msg = messages.nav(**rep)
        self.nav_pub.put(dumps(msg))

    def status(self) -> dict:
        ag = self.agent
        bb = ag.helm.bb if ag is not None else None
        leg = bb.num("LEG") if bb is not None else None
        lane = None
        pas = None
        if ag is not None and self.mission_plan is not None:
            lg = self._current_leg()
            if lg is not None:
                pas, lane = lg.pass_index, lg.lane
        return {"schema": "fleetplan.status/1", "name": self.name, "t": float(self.now()), "state": self.state,
                "leg": None if leg is None else str(int(leg)), "pass": pas, "lane": lane,
                "rejected_messages": self.tally.rejected, "malformed_messages": self.tally.malformed,
                "plan_id": self.plan_id, "retimed": len(self.retimed)}

    def _publish_status(self, force: bool = False) -> None:
        t = self.now()
        if not force and t < self._next_status:
            return
        self._next_status = t + STATUS_PERIOD_S
        self.status_pub.put(dumps(self.status()))

    def _on_status_query(self, query) -> None:
        with self.lock:
            st = self.status()
        query.reply(query.key_expr, dumps(st))

    def final(self) -> dict:
        """Everything the run directory needs from this agent (its logs, events, rejections)."""
        ag = self.agent
        if ag is None:
            return {"name": self.name, "loaded": False, "tally": self.tally.as_dict()}
        nav = {k: v.tolist() for k, v in ag.nav_table().items()}
        helm = {k: v.tolist() for k, v in ag.helm_table().items()}
        events = sorted(list(ag.events) + self.node_events)
        return {"name": self.name, "loaded": True, "nav": nav, "helm": helm, "events": events,
                "filter": {k: (v if isinstance(v, (int, float, str, bool)) or v is None else str(v))
                           for k, v in dict(ag.filter.stats).items()},
                "done": bool(ag.done), "state": self.state, "mission": self.mission_text,
                "tally": self.tally.as_dict(), "retimed": self.retimed, "profile": dict(self.prof)}

    def _on_finish(self, query) -> None:
        with self.lock:
            doc = self.final()
        query.reply(query.key_expr, json.dumps(doc).encode())
        self.finished.set()

    # -- life -----------------------------------------------------------------------------
    def run(self, timeout_s: float | None = None) -> None:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.finished.wait(0.2):
            if deadline is not None and time.monotonic() > deadline:
                break
            if self.agent is not None and self.plan0 is None and self.plan_sha:
                try:
                    self.fetch_plan()
                except Exception as exc:          # tried again on the next round
                    self.log(f"{self.name}: plan fetch failed: {exc}")
        time.sleep(0.1)

    def close(self) -> None:
        try:
            self.token.undeclare()
            self.session.close()
        except Exception:
            pass
