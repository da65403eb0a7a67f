"""A vehicle agent as a Zenoh process (`fleetplan agent`).

    node = AgentNode("auv1", "alpha", key, connect=["tcp/127.0.0.1:7447"], sim=True, out=run_dir)
    node.run()            # until told to finish (dry run) or interrupted

- declares its liveliness token `fleetplan/<fleet>/alive/<name>`;
- receives its mission through the queryable `.../vehicle/<name>/mission` and answers with an
  acknowledgement (`fleetplan.ack/1`, signed by the vehicle);
- verifies every mission and command with the fleet key: unauthenticated, forged, stale,
  replayed, other-fleet and not-from-its-dispatcher messages are rejected, counted and logged;
- publishes `nav` (1 Hz of its clock) and `status` (every 10 s, and on change), answers status queries;
- in a dry run (`sim=True`) it drives no hardware: the simulator's lockstep sample
  `fleetplan/<fleet>/sim/steps` brings the tick's sensor readings and the messages that reached
  the vehicle (through the simulator's acoustic link model), and its answer on
  `.../sim/<name>/act` carries its actuators (fleetplan.fleet.lockstep).
  Commands then arrive only that way (a submerged vehicle hears only the modem). Live, commands
  arrive on `.../vehicle/<name>/cmd` and the fleet-wide `cmd` directly.

It never listens: it connects to the endpoints it is given.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import zenoh

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Rejected, Signer, Verifier
from fleetplan.bus.session import open_session
from fleetplan.clock import SimClock
from fleetplan.fleet import collab, compact, hold, lockstep
from fleetplan.fleet.plan_doc import plan_from_doc
from fleetplan.fleet.retiming import apply_retime, retime_updates
from fleetplan.fleet.wire import Tally, dumps, parse, payload_bytes
from fleetplan.vehicle_io import Actuators, SensorReading, readings_from

NAV_PERIOD_S = 1.0
STATUS_PERIOD_S = 10.0
CLOCK_WAIT_S = 10.0       # a dry-run agent waits this long for the simulator's clock before it goes alive
DISPATCHER = "dispatcher"


_EPOCH = re.compile(rb'"epoch":"([^"\\]{1,64})"')


def _peek_epoch(payload: bytes) -> str | None:
    """The mission's `epoch`, read without parsing (unverified: checked against the signed one)."""
    m = _EPOCH.search(payload)
    return m.group(1).decode("utf-8", "replace") if m else None


class QueueDriver:
    """The vehicle as the simulator presents it over Zenoh: readings in (the step's column
    blocks, taken whole by the agent's filter as in the in-process run), actuators out."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.pending: list = []          # [stream, column names, columns] per stream
        self.last = Actuators()

    def take(self) -> list:
        out, self.pending = self.pending, []
        return out

    def read(self) -> list[SensorReading]:
        return readings_from(self.take())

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
        self.clock_heard = threading.Event()
        self.vehicle_params = None
        self.sound_speed = None
        self.retimed: list[dict] = []
        self.pending_swap = None
        self.rebuilt = False             # the helm was rebuilt from a re-timed plan (legs renumbered)
        # formation keeping on the measured lanes (fleetplan.fleet.collab); FLEETPLAN_FORMATION=off
        # turns it off (to measure what it does)
        self.formation = os.environ.get("FLEETPLAN_FORMATION", "on").lower() not in ("off", "0", "false", "no")
        self.formation_gains = collab.FormationGains()
        self._lane_nominal: dict[str, float] = {}
        self._next_trim = -math.inf
        self.trims = {"n": 0, "max_abs_mps": 0.0}
        self.prof = {"steps": 0, "step_s": 0.0, "step_cpu_s": 0.0, "decode_s": 0.0, "agent_s": 0.0, "put_s": 0.0}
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
            # the lockstep (fleetplan.fleet.lockstep): each tick's steps in, this vehicle's
            # actuators out at once (express: not held back to fill a batch), never dropped; the
            # default priority, so that a tick's nav report goes out before its answer
            self.act_pub = s.declare_publisher(keys.sim(fleet, name, "act"), express=True,
                                               congestion_control=zenoh.CongestionControl.BLOCK)
            self._decl += [s.declare_subscriber(keys.sim_steps(fleet), self._on_steps),
                           s.declare_queryable(keys.sim(fleet, name, "finish"), self._on_finish),
                           s.declare_subscriber(keys.sim_clock(fleet), self._on_clock)]
        else:
            self._decl += [s.declare_subscriber(keys.vehicle(fleet, name, "cmd"), self._on_cmd_sample),
                           s.declare_subscriber(keys.fleet_cmd(fleet), self._on_cmd_sample)]
        if sim:
            # alive only once the simulator's clock is heard: a mission signed on the sim clock
            # and checked against this agent's unset one read as stale, was refused and counted
            # among the rejected messages (a start-up race, not an attack)
            self.clock_heard.wait(CLOCK_WAIT_S)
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
            msg = parse(payload_bytes(sample), expect="fleetplan.clock/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, None)
            return
        with self.lock:
            if self.agent is None or self.state in ("waiting", "ready"):
                self.sim_t = float(msg["t"])
        self.clock_heard.set()

    # -- the mission ----------------------------------------------------------------------
    def _on_mission(self, query) -> None:
        payload = payload_bytes(query)
        ok, reason, plan_id = False, "", ""
        try:
            # live without a clock, "now" is counted from the mission's own epoch: read it from
            # the bytes (parsing 136 kB twice cost 1.5 ms), then hold the signed one to it
            epoch = _peek_epoch(payload) if not self.sim and self.live_clock is None else None
            with self.lock:
                now = self.now(epoch)
                msg = self.verifier.verify(payload, now, senders={self.dispatcher})
                messages.validate(msg, expect="fleetplan.mission/1")
                if epoch is not None and msg["epoch"] != epoch:
                    raise Rejected("mission epoch read before verification differs from the signed one")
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
        from fleetplan.agent.agent import AgentConfig
        from fleetplan.agent.from_plan import make_agent, mission_staging

        if "plan" not in msg or not isinstance(msg["plan"], dict):
            raise messages.BadMessage("fleetplan.mission/1: 'plan' (the plan flown) is needed")
        plan = plan_from_doc(msg["plan"])
        names = [v.name for v in plan.vehicles]
        if self.name not in names:
            raise Rejected(f"the plan has no vehicle '{self.name}'")
        declination = mission_declination_deg(msg, plan)
        helm = helm_from_text(plan, self.name, msg["bhv"])
        if self.sim:
            self._fetch_sim_config()
            sound_speed, params = self.sound_speed, self.vehicle_params
        else:
            sound_speed = float(msg.get("sound_speed_mps", 1500.0))
            params = msg.get("vehicle_params") or {}
        # launch waits for the dispatcher's DEPLOY (a synchronised start), then keeps the plan's time
        self.agent = make_agent(plan, self.name, helm, QueueDriver(self.name), self.clock,
                                base=AgentConfig.for_vehicle(params), sound_speed_mps=sound_speed,
                                declination_deg=declination, deploy_time_s=math.inf,
                                staging=mission_staging(plan, self.name, helm))
        # the whole plan (for re-timing aboard) comes next, checked against this digest; a
        # mission delivered again for the same plan keeps the copy already fetched
        sha = str(msg.get("plan_sha256", ""))
        if not sha or sha != getattr(self, "plan_sha", None) or self.plan0 is None:
            self.plan0 = None
        self.plan = self.plan0
        self.plan_sha = sha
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
            plan = plan_from_doc(json.loads(data))      # in memory: 1.7 MB through a file cost ~1 s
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
            rt = msg.get("retime")
            if not isinstance(rt, dict):
                rt = up.get("retime") if isinstance(up, dict) else None
                up = None                           # the form before behaviour updates: derived aboard
            if msg["command"] == "UPDATE" and isinstance(rt, dict):
                dl = msg.get("deadlines")
                self.apply("RETIME", float(rt["t_now"]), pass_index=int(rt["pass"]), delta_s=float(rt["delta_s"]),
                           updates=None if up is None or msg.get("rebuild") else dict(up),
                           deadlines={int(k): float(v) for k, v in dl.items()} if isinstance(dl, dict) else None)
            else:
                self.apply(msg["command"], float(msg["auth"]["t"]), updates=up)
        except Rejected as exc:
            self._reject(exc.reason, key)
        except (messages.BadMessage, KeyError, TypeError, ValueError) as exc:
            self.tally.add("malformed", str(exc), key, now)
            self.log(f"{self.name}: malformed command dropped: {exc}")

    def apply(self, command: str, t: float, *, updates: dict | None = None, pass_index=None, delta_s=None,
              deadlines: dict | None = None) -> None:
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
            self._hold()
            self.state = "hold"
        elif command == "RESUME" and self.state == "hold":
            helm.post(hold.HOLD_VAR, "false")
            helm.post("DEPLOY", "true")
            self.state = "deployed"
        elif command == "ABORT":
            helm.post(hold.HOLD_VAR, "false")
            helm.post("DEPLOY", "false")
            helm.post("MISSION", "aborted")
            self.state = "aborted"
        elif command == "RETURN" and self.state in ("deployed", "hold"):
            from fleetplan.agent.mission import legs_of
            legs = legs_of(self.mission_plan.vehicle(self.name))
            if legs:
                helm.post(hold.HOLD_VAR, "false")
                helm.post("LEG", float(legs[-1].index))
                helm.post("DEPLOY", "true")
                self.state = "deployed"
        elif command == "RETIME":
            self._retime(float(t), int(pass_index), float(delta_s), updates=updates, deadlines=deadlines)
        elif command == "UPDATE" and updates:
            self.apply_updates(updates)
        self._publish_status(force=True)

    def _hold(self) -> None:
        """Hold here, submerged: the hold pair (`fleetplan.fleet.hold`) on the vehicle's present
        position and depth; the mission's legs idle until RESUME."""
        helm = self.agent.helm
        bb = helm.bb
        depth = bb.num("NAV_DEPTH")
        radius, speed = hold.hold_geometry(self.mission_plan)
        params = hold.hold_params(bb.num("NAV_X"), bb.num("NAV_Y"),
                                  float(self.agent._depth_m if depth is None else depth),
                                  orbit_radius_m=radius, speed_mps=speed)
        if any(b.name == hold.STATION for b in helm.behaviors):
            self.apply_updates({n: " # ".join(f"{k}={v}" for k, v in ps.items()) for n, ps in params.items()})
        else:
            for b in hold.hold_behaviours(params):
                helm.add(b)
        helm.post(hold.HOLD_VAR, "true")
        helm.post("DEPLOY", "false")
        self.node_events.append((self.now(), f"hold at {params[hold.STATION]['station_pt']}, "
                                             f"depth {params[hold.DEPTH]['depth']} m"))

    def keep_formation(self, t: float) -> float | None:
        """On a measured lane, trim the LaneRun's speed (an update of its `speed`, bounded by
        `FormationGains.max_trim_mps` and the lane's speed limits) from the neighbours' latest
        reports, so the line stays abreast; off the lanes, the nominal speed comes back.
        Before its gate a LaneRun times itself to the gate (its `speed` is the speed after it),
        so the trim acts where the timing no longer does: from the gate to the lane's end."""
        if t < self._next_trim or self.agent is None or self.mission_plan is None:
            return None
        self._next_trim = t + NAV_PERIOD_S
        cur = self._current_leg()
        bb = self.agent.helm.bb
        if cur is None or cur.kind != "lane":
            for name, (v, lo, hi) in list(self._lane_nominal.items()):
                b = self.behaviour(name)
                if b is not None:
                    self.apply_updates({name: collab.lane_restore_update(v, lo, hi)})
                del self._lane_nominal[name]
            return None
        b = self.behaviour(f"leg{cur.index:03d}_lane_p{cur.pass_index}")
        x, y = bb.num("NAV_X"), bb.num("NAV_Y")
        if b is None or x is None or y is None:
            return None
        hdg = b.heading if getattr(b, "heading", None) is not None else bb.num("NAV_HEADING", 0.0)
        own = collab.Report(self.name, t, y, x, bb.num("NAV_HEADING", hdg), bb.num("NAV_SPEED", 0.0))
        nbrs = [collab.Report(c.name, c.time_s, c.y_m, c.x_m, c.heading_deg, c.speed_mps)
                for c in bb.contacts.values() if c.name != self.name]
        trim = collab.speed_trim(own, nbrs, hdg, t, self.formation_gains)
        v, lo, hi = self._lane_nominal.setdefault(b.name, (float(b.speed), float(b.speed_min), float(b.speed_max)))
        if b._lane is None:
            return None                 # the lane not yet placed (no ship fix): nothing to trim against
        demand = collab.lane_demand_mps(float(b.along_m), b.gate_time, t, v)
        self.apply_updates({b.name: collab.lane_trim_update(demand, lo, hi, trim)})
        self.trims["n"] += 1
        self.trims["max_abs_mps"] = max(self.trims["max_abs_mps"], abs(trim))
        return trim

    def behaviour(self, name: str):
        """The running helm's behaviour `name` (in the helm, or waiting in the leg staging)."""
        ag = self.agent
        b = next((x for x in ag.helm.behaviors if x.name == name), None)
        if b is None and ag.staging is not None:
            b = next((x for xs in ag.staging.waiting.values() for x in xs if x.name == name), None)
        return b

    def apply_updates(self, updates: dict) -> list[str]:
        """MOOS `updates` ("param=value # param=value") to the named behaviours of the running
        helm, in place (its state, the legs flown, stays); a name that is no behaviour is posted
        to the blackboard as a variable. Returns the parameters refused."""
        bad = []
        for target, value in updates.items():
            b = self.behaviour(str(target))
            if b is None:
                self.agent.helm.post(str(target), value)
                continue
            for pair in str(value).split("#"):
                p, _, v = pair.partition("=")
                if p.strip():
                    try:
                        ok = b.set_param(p.strip().lower(), v.strip())
                    except Exception:     # noqa: BLE001 — a bad update (UserError, ValueError...) is refused, not fatal
                        ok = False
                    if not ok:
                        bad.append(f"{target}.{p.strip()}")
            b.on_set_param_complete()
        if bad:
            self.node_events.append((self.now(), f"updates refused: {', '.join(bad)}"))
        return bad

    def _retime(self, t_now: float, pass_index: int, delta_s: float, *, updates: dict | None = None,
                deadlines: dict | None = None) -> None:
        """Re-time the plan as the dispatcher did, and take it into the running helm as
        behaviour updates (the dispatcher's, or derived aboard from the compact frame: the
        same function of the same plan and frame); the helm is rebuilt only when the new legs
        do not map onto the mission's."""
        from fleetplan.errors import UserError

        if self.plan0 is None:
            self.node_events.append((self.now(), "re-timing missed: the whole plan has not arrived"))
            return
        try:
            new = apply_retime(self.plan, self.plan0, t_now=t_now, pass_index=pass_index, delta_s=delta_s)
        except UserError as exc:
            self.node_events.append((self.now(), f"re-timing refused: {exc}"))
            return
        before, self.plan = self.plan, new
        rec = {"pass": pass_index, "delta_s": delta_s, "t_now": t_now}
        if self.pending_swap is None and not self.rebuilt:
            if updates is None:
                ch = retime_updates(self.mission_plan, before, new, self.name, t_now)
                if ch is not None:
                    updates, deadlines = ch["updates"], ch["deadlines"]
            if updates is not None:
                self.apply_updates(updates)
                if self.agent.staging is not None:
                    self.agent.staging.deadlines.update({int(k): float(v) for k, v in (deadlines or {}).items()})
                t = self.now()
                self.retimed.append(dict(rec, t=t, updates=len(updates)))
                self.node_events.append((t, f"re-timed: pass {pass_index} gate {delta_s:+.1f} s; "
                                            f"{len(updates)} behaviours updated"))
                return
        self.pending_swap = rec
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
        from fleetplan.agent.from_plan import mission_staging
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
        ag.staging = mission_staging(flown, self.name, helm)
        ag._ship_posted_t = None
        self.mission_plan, self._legs = flown, None
        self.mission_text = text
        rec = dict(self.pending_swap, t=t, rebuilt=True)
        self.retimed.append(rec)
        self.rebuilt = True
        self.pending_swap = None
        self.node_events.append((t, f"re-timed: pass {rec['pass']} gate {rec['delta_s']:+.1f} s; "
                                    f"new legs from t = {t:.1f} s"))

    # -- the lockstep with the simulator ----------------------------------------------------
    def _on_steps(self, sample) -> None:
        """A tick's `fleetplan.steps/1`: this vehicle's part read, stepped, answered on `act`."""
        a0 = time.thread_time()
        try:
            tick, msg = lockstep.decode_step(payload_bytes(sample), self.name)
        except messages.BadMessage as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, self.now())
            return
        if msg is None:
            return                      # this tick is not for this vehicle (lost, or not in the run)
        a = time.perf_counter()
        ac = time.thread_time()
        with self.lock:
            reply = self.step(msg)
        reply["tick"] = tick
        data = lockstep.encode_act(reply)
        prof = self.prof
        prof["steps"] += 1
        prof["step_s"] += time.perf_counter() - a
        b = time.thread_time()
        prof["step_cpu_s"] += b - ac
        prof["decode_s"] += ac - a0
        self.act_pub.put(data)
        prof["put_s"] += time.thread_time() - b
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
        cols = msg.get("columns")
        ag.driver.pending = cols if cols is not None else lockstep.blocks_of_rows(msg["readings"])
        if self.pending_swap is not None:
            self._maybe_swap()
        if self.formation and self.state == "deployed":
            self.keep_formation(t)
        c = time.thread_time()
        a = ag.step()
        self.prof["agent_s"] += time.thread_time() - c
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
