"""One MAVLink vehicle in a dispatch, answering on the bus as a native agent does.

    bridge = MavlinkBridge("auv3", "udpout:10.0.0.13:14550", plan, session=s, fleet="bayview",
                           signer=Signer(key, "bayview", "auv3"), clock=WallClock(epoch_unix),
                           verifier=Verifier(key, "bayview"), command_senders={"dispatcher"})
    bridge.start()            # heartbeat; telemetry -> .../vehicle/auv3/{nav,status} and the alive
                              # token; the mission queryable; cmd subscribers
    ...                       # the dispatcher's mission request uploads and verifies; DEPLOY starts
    bridge.close()

To the dispatcher (fleetplan.fleet.dispatcher) the vehicle is one more agent:

- **mission**: a signed `fleetplan.mission/1` on `fleetplan/<fleet>/vehicle/<name>/mission` is
  answered with a signed `fleetplan.ack/1` once the vehicle's waypoints are uploaded, read back
  and compared (the `.bhv` text is for native agents). The waypoints come from the plan the
  bridge was given, else from the mission's own `plan` (the vehicle's part of plan.json, as the
  dispatcher sends it). A repeated request for a plan already loaded is acknowledged at once;
  a refusal carries the vehicle's reason (e.g. MAV_MISSION_NO_SPACE).
- **commands** (`fleetplan.cmd/1` on the vehicle's or the fleet's `cmd` key, from
  `command_senders`): DEPLOY arms and sends MAV_CMD_MISSION_START at the plan's launch time (the
  first waypoint's `t`; a repeated DEPLOY is no new start); HOLD / RESUME =
  MAV_CMD_DO_PAUSE_CONTINUE; ABORT and RETURN = SURFACE mode (ArduSub has no return-to-launch);
  UPDATE carrying a `retime` re-times the plan as the native agents do
  (fleetplan.fleet.retiming) and uploads the new mission, resuming at the item now due;
  other UPDATEs have no MAVLink meaning and are refused.
- **states** in status reports use the native agents' words (waiting, ready, deployed, hold,
  aborted, done) and nav `mode` theirs (idle, active, allstop, done); see telemetry.py.

While the mission runs, the bridge keeps the vehicle on the plan's schedule by speed
(fleetplan.mavlink.schedule): once a second, MAV_CMD_DO_CHANGE_SPEED to the leg's planned speed
plus a share of the along-path lag. Its clock must be the plan's (a dry run's fast-forwarded
vehicle needs a clock running as fast: `FastClock`).
"""

from __future__ import annotations

import json
import math
import tempfile
import threading
import time
from pathlib import Path

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Rejected
from fleetplan.errors import UserError
from fleetplan.geodesy import geodetic_to_ned
from fleetplan.mavlink.link import Link, LinkError, mav
from fleetplan.mavlink.mission_items import plan_mission
from fleetplan.mavlink.schedule import Schedule
from fleetplan.mavlink.telemetry import TelemetryPublisher, plan_waypoint_of, state_of
from fleetplan.mavlink.upload import LoadReport, load_mission
from fleetplan.mavlink.vehicle import SUB_MODES
from fleetplan.plan import Plan, read_plan

COMMAND_TIMEOUT_S = 1.0
SURFACE = (mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, SUB_MODES["SURFACE"])
STEPS = {
    "DEPLOY": [(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), (mav.MAV_CMD_MISSION_START, 0.0, 0.0)],
    "HOLD": [(mav.MAV_CMD_DO_PAUSE_CONTINUE, 0.0)],
    "RESUME": [(mav.MAV_CMD_DO_PAUSE_CONTINUE, 1.0)],
    "ABORT": [SURFACE],
    "RETURN": [SURFACE],
}


class FastClock:
    """Plan time running `scale` times faster than the wall from `t0` now: the clock of a dry
    run whose simulated MAVLink vehicles fly at `time_scale = scale`."""

    def __init__(self, t0: float, scale: float = 1.0) -> None:
        self.t0, self.scale, self._m0 = float(t0), float(scale), time.monotonic()

    def now(self) -> float:
        return self.t0 + (time.monotonic() - self._m0) * self.scale


class EpochClock:
    """Live: seconds since the plan's epoch by the system clock; the epoch is the plan's when
    one is given, else taken from the first mission message (as a native agent does)."""

    def __init__(self, epoch_unix_s: float | None = None) -> None:
        self.epoch_unix_s = epoch_unix_s

    def set_epoch(self, iso: str) -> None:
        if self.epoch_unix_s is None:
            from fleetplan.plan import parse_epoch
            self.epoch_unix_s = parse_epoch(iso).timestamp()

    def now(self) -> float:
        return time.time() - (self.epoch_unix_s or 0.0)


class SimClockFollower:
    """Dry runs: the simulator's time, from `fleetplan/<fleet>/sim/clock` (fleetplan.clock/1);
    for a bridge (and a simulated vehicle) taking part in a lockstep dry run."""

    def __init__(self, session, fleet: str, t0: float = 0.0) -> None:
        self.t = float(t0)
        self._sub = session.declare_subscriber(keys.sim_clock(fleet), self._on_clock)

    def _on_clock(self, sample) -> None:
        try:
            msg = messages.validate(json.loads(bytes(sample.payload.to_bytes())), expect="fleetplan.clock/1")
        except (ValueError, messages.BadMessage):
            return
        self.t = max(self.t, float(msg["t"]))

    def now(self) -> float:
        return self.t

    def close(self) -> None:
        self._sub.undeclare()


def plan_from_doc(doc: dict) -> Plan:
    """A Plan from plan.json's JSON object (what a mission message carries)."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "plan.json"
        path.write_text(json.dumps(doc))
        return read_plan(path)


class MavlinkBridge:
    def __init__(self, name: str, device: str, plan: Plan | None = None, *, session, fleet: str, signer,
                 clock, verifier=None, heartbeat_timeout_s: float = 10.0, lost_after_s: float = 3.0,
                 command_senders: set[str] | None = None, keep_schedule: bool = True,
                 schedule_period_s: float = 1.0, system: int | None = None, log=None) -> None:
        self.name, self.device = keys.check_name("vehicle", name), device
        self.session, self.fleet, self.signer, self.clock = session, fleet, signer, clock
        self.verifier = verifier
        self.command_senders = command_senders
        self.heartbeat_timeout_s, self.lost_after_s = heartbeat_timeout_s, lost_after_s
        self.keep_schedule, self.schedule_period_s = keep_schedule, schedule_period_s
        self.log = log or (lambda text: None)
        self.system = system              # the vehicle's MAVLink system id (None: the first seen)
        self.link: Link | None = None
        self.rx_lock = threading.Lock()
        self.sign_lock = threading.Lock()
        self.load_lock = threading.Lock()
        self.telemetry: TelemetryPublisher | None = None
        self.loaded: LoadReport | None = None
        self.loaded_plan_id: str | None = None
        self.rejected = 0
        self.events: list[tuple[float, str]] = []
        self.retimed: list[dict] = []
        self._decl = []
        self._closing = threading.Event()
        self._deployed = False
        self._last_speed_t = -math.inf
        self._last_speed_cmd: float | None = None
        self.speed_commands = 0
        self.plan = self.plan0 = self.vehicle = self.schedule = None
        self.items = []
        self._fixed_plan = plan is not None
        if plan is not None:
            self._set_plan(plan, original=plan)

    def _set_plan(self, plan: Plan, *, original: Plan | None = None) -> None:
        try:
            vehicle = plan.vehicle(self.name)
        except KeyError:
            raise Rejected(f"the plan has no vehicle '{self.name}'") from None
        self.plan, self.vehicle = plan, vehicle
        if original is not None:
            self.plan0 = original
        self.items = plan_mission(plan, vehicle)
        self.schedule = Schedule.for_plan(plan, vehicle) if self.keep_schedule else None
        if self.telemetry is not None:
            self.telemetry.origin, self.telemetry.vehicle, self.telemetry.items = plan.origin, vehicle, self.items

    def event(self, text: str) -> None:
        self.events.append((self.clock.now(), text))
        self.log(f"{self.name}: {text}")

    # --- mission -------------------------------------------------------------------------
    def connect(self) -> None:
        if self.link is None:
            self.link = Link.open(self.device)
        if self.link.target is None:
            self.link.wait_vehicle(self.heartbeat_timeout_s, system=self.system)

    def load(self) -> LoadReport:
        """Upload, read back and compare this vehicle's mission (LinkError with the reason)."""
        if not self.items:
            raise LinkError("no plan for this vehicle yet", reason="no_plan")
        self.connect()
        with self.rx_lock:
            self.loaded = None
            self.loaded = load_mission(self.link, self.items)
        return self.loaded

    # --- commands ------------------------------------------------------------------------
    def _command_long(self, command: int, *params) -> int | None:
        """COMMAND_LONG until its COMMAND_ACK (3 tries); the result, or None when none came."""
        t = self.link.target
        p = list(params) + [0.0] * (7 - len(params))
        with self.rx_lock:
            for _ in range(3):
                self.link.send("command_long", t.system, t.component, command, 0, *p)
                deadline = time.monotonic() + COMMAND_TIMEOUT_S
                while (left := deadline - time.monotonic()) > 0:
                    ack = self.link.recv("COMMAND_ACK", left)
                    if ack is not None and ack.command == command:
                        return ack.result
        return None

    def command(self, command: str, updates: dict | None = None) -> tuple[bool, str]:
        """Carry out one fleet command; (ok, reason)."""
        if self.link is None or self.link.target is None:
            return False, "not connected"
        if command == "UPDATE":
            rt = (updates or {}).get("retime")
            if isinstance(rt, dict):
                return self.retime(float(rt["t_now"]), int(rt["pass"]), float(rt["delta_s"]))
            return False, "UPDATE has no MAVLink equivalent (only a re-timing)"
        steps = STEPS.get(command)
        if steps is None:
            return False, f"{command} has no MAVLink equivalent"
        if command == "DEPLOY":
            if self.loaded is None:
                return False, "no verified mission loaded"
            if self._deployed:
                return True, "already deployed"     # a repeated DEPLOY (re-sent until seen) is no new start
            ok, reason = self._run_steps(steps[:1])
            if ok:
                self._deployed = True
                self._start_at(self.vehicle.waypoints[0].t, steps[1:])
            return ok, reason
        return self._run_steps(steps)

    def _start_at(self, t_start: float, steps) -> None:
        """MAV_CMD_MISSION_START at the plan's launch time (an autopilot has no clock for it)."""
        def wait_then_start():
            while not self._closing.is_set() and self.clock.now() < t_start:
                self._closing.wait(0.02)
            if not self._closing.is_set():
                ok, reason = self._run_steps(steps)
                self.event("mission started" if ok else f"mission start failed: {reason}")
                if not ok and self.telemetry is not None:
                    self.telemetry.publish_status({"command": "DEPLOY", "command_ok": False, "reason": reason})
        threading.Thread(target=wait_then_start, name=f"mavlink-start-{self.name}", daemon=True).start()

    def _run_steps(self, steps) -> tuple[bool, str]:
        for cmd, *params in steps:
            result = self._command_long(cmd, *params)
            if result != mav.MAV_RESULT_ACCEPTED:
                name = ("no COMMAND_ACK" if result is None else
                        mav.enums["MAV_RESULT"][result].name if result in mav.enums["MAV_RESULT"] else str(result))
                return False, f"{mav.enums['MAV_CMD'][cmd].name}: {name}"
        return True, ""

    def retime(self, t_now: float, pass_index: int, delta_s: float) -> tuple[bool, str]:
        """Re-time as the dispatcher and the native agents do, then upload the new mission and
        resume it at the first waypoint not yet due."""
        from fleetplan.fleet.retiming import apply_retime

        if self.plan0 is None:
            return False, "re-timing needs the whole plan (not received from the dispatcher)"
        try:
            new = apply_retime(self.plan, self.plan0, t_now=t_now, pass_index=pass_index, delta_s=delta_s)
        except UserError as exc:
            self.event(f"re-timing refused: {exc}")
            return False, f"re-timing refused: {exc}"
        old_items = self.items
        self._set_plan(new)
        if [(i.x, i.y, i.z, i.command) for i in self.items] != [(i.x, i.y, i.z, i.command) for i in old_items]:
            try:
                self.load()
            except LinkError as exc:
                self.event(f"re-timed mission not loaded: {exc}")
                return False, str(exc)
            resume = next((it.seq for it in self.items if it.waypoint is not None
                           and self.vehicle.waypoints[it.waypoint].t > self.clock.now()), None)
            if resume is not None and self._deployed:
                t = self.link.target
                self.link.send("mission_set_current", t.system, t.component, resume)
        rec = {"t": round(self.clock.now(), 3), "pass": pass_index, "delta_s": delta_s}
        self.retimed.append(rec)
        self.event(f"re-timed: pass {pass_index} gate {delta_s:+.1f} s")
        return True, ""

    # --- the bus -------------------------------------------------------------------------
    def _verified(self, payload: bytes, expect: str) -> dict:
        if self.verifier is not None:
            msg = self.verifier.verify(payload, self.clock.now(), senders=self.command_senders)
        else:
            msg = json.loads(payload)
        return messages.validate(msg, expect=expect)

    def _on_cmd(self, sample) -> None:
        try:
            msg = self._verified(bytes(sample.payload.to_bytes()), "fleetplan.cmd/1")
        except (Rejected, messages.BadMessage, ValueError):
            self.rejected += 1
            return
        if msg["vehicle"] not in ("*", self.name):
            return
        updates = dict(msg.get("updates") or {})
        if isinstance(msg.get("retime"), dict) and "retime" not in updates:
            updates["retime"] = msg["retime"]      # a re-timing carried beside behaviour updates
        ok, reason = self.command(msg["command"], updates)
        self.event(f"command {msg['command']}: {'ok' if ok else reason}")
        if self.telemetry is not None:
            self.telemetry.publish_status({"command": msg["command"], "command_ok": ok, "reason": reason})

    def _on_mission(self, query) -> None:
        plan_id, ok, reason = "", False, ""
        try:
            raw = bytes(query.payload.to_bytes()) if query.payload is not None else b""
            if hasattr(self.clock, "set_epoch"):
                doc = json.loads(raw) if raw else None
                epoch = doc.get("epoch") if isinstance(doc, dict) else None
                if isinstance(epoch, str):
                    self.clock.set_epoch(epoch)
            msg = self._verified(raw, "fleetplan.mission/1")
            plan_id = str(msg["plan_id"])
            if msg["vehicle"] != self.name:
                raise Rejected(f"mission for '{msg['vehicle']}', not this vehicle")
            with self.load_lock:
                if self.loaded is not None and self.loaded_plan_id == plan_id:
                    ok = True                 # a repeated request (its reply was slow or lost)
                else:
                    if self._deployed:
                        raise Rejected("mission refused: vehicle is deployed")
                    if not self._fixed_plan:
                        if not isinstance(msg.get("plan"), dict):
                            raise messages.BadMessage("fleetplan.mission/1: 'plan' (the plan flown) is needed")
                        self._set_plan(plan_from_doc(msg["plan"]), original=self.plan0)
                        self._fetch_whole_plan(str(msg.get("plan_sha256", "")))
                    self.load()
                    self.loaded_plan_id = plan_id
                    ok = True
                    self.event(f"mission {plan_id} loaded and verified ({len(self.items)} items)")
        except Rejected as exc:
            self.rejected += 1
            reason = exc.reason
        except (messages.BadMessage, ValueError, UserError) as exc:
            reason = f"malformed: {exc}"
        except LinkError as exc:
            reason = str(exc)
            self.event(f"mission not loaded: {exc}")
        ack = {"schema": "fleetplan.ack/1", "vehicle": self.name, "plan_id": plan_id, "ok": ok,
               "reason": reason, "source": "mavlink", "items": len(self.items),
               "state": "ready" if ok else "waiting"}
        try:
            with self.sign_lock:
                query.reply(query.key_expr, self.signer.sign(ack, self.clock.now()))
        finally:
            # the querier's get() ends when the query is finalised; an exception's traceback
            # may hold this frame (and so the query) alive until the garbage collector runs
            query.drop()
        if ok and self.telemetry is not None:
            self.telemetry.publish_status()

    def _fetch_whole_plan(self, sha: str) -> None:
        """The whole plan (re-timing needs every vehicle's), from the dispatcher's plan
        queryable, accepted only if it matches the signed mission's digest."""
        import hashlib

        if not sha:
            return
        try:
            for reply in self.session.get(keys.dispatcher(self.fleet, "plan"), timeout=5.0):
                if reply.ok is None:
                    continue
                data = bytes(reply.ok.payload.to_bytes())
                if hashlib.sha256(data).hexdigest() == sha:
                    whole = plan_from_doc(json.loads(data))
                    self._set_plan(whole, original=whole)
                    return
                self.rejected += 1
        except Exception as exc:     # no dispatcher plan queryable: re-timing will be refused
            self.event(f"whole plan not fetched: {exc}")

    def _keep_schedule(self, view, t: float) -> None:
        """On each position fix (telemetry thread): a speed command when one is due."""
        if (self.schedule is None or self.plan is None or state_of(view) != "deployed"
                or t - self._last_speed_t < self.schedule_period_s - 1e-3):
            return
        self._last_speed_t = t
        n, e, _ = geodetic_to_ned(view.lat, view.lon, self.plan.origin)
        k = plan_waypoint_of(self.items, view.seq)
        cmd, lag = self.schedule.speed_command(t, float(n), float(e), view.depth,
                                               None if k is None else max(k - 1, 0))
        self.telemetry.status_extra["schedule_lag_m"] = round(lag, 2)
        if cmd is None or (self._last_speed_cmd is not None and abs(cmd - self._last_speed_cmd) < 0.02):
            return
        tg = self.link.target
        # not waiting for the COMMAND_ACK here (the telemetry thread must not block); a lost
        # command is replaced by the next one a second later
        self.link.send("command_long", tg.system, tg.component, mav.MAV_CMD_DO_CHANGE_SPEED, 0,
                       1.0, cmd, -1.0, 0.0, 0.0, 0.0, 0.0)
        self._last_speed_cmd = cmd
        self.speed_commands += 1

    # --- lifetime ------------------------------------------------------------------------
    def start(self) -> "MavlinkBridge":
        """Wait for the vehicle's heartbeat, then answer on the bus (LinkError when none comes)."""
        self.connect()
        self.telemetry = TelemetryPublisher(
            self.link, self.name, session=self.session, fleet=self.fleet, signer=self.signer, clock=self.clock,
            origin=self.plan.origin if self.plan else None, vehicle=self.vehicle, items=self.items,
            lost_after_s=self.lost_after_s, rx_lock=self.rx_lock, on_position=self._keep_schedule,
            sign_lock=self.sign_lock, rejected=lambda: self.rejected,
            loaded=lambda: self.loaded is not None,
            periods_on_clock=isinstance(self.clock, SimClockFollower)).start()

        def in_thread(fn):
            # commands wait for COMMAND_ACKs: not on Zenoh's callback thread
            return lambda s: threading.Thread(target=fn, args=(s,), daemon=True).start()

        self._decl = [
            self.session.declare_subscriber(keys.vehicle(self.fleet, self.name, "cmd"), in_thread(self._on_cmd)),
            self.session.declare_subscriber(keys.fleet_cmd(self.fleet), in_thread(self._on_cmd)),
            self.session.declare_queryable(keys.vehicle(self.fleet, self.name, "mission"), self._on_mission),
        ]
        return self

    def close(self) -> None:
        self._closing.set()
        for d in self._decl:
            try:
                d.undeclare()
            except Exception:
                pass
        self._decl = []
        if self.telemetry is not None:
            self.telemetry.stop()
        if self.link is not None:
            self.link.close()
