"""The dispatcher (`fleetplan dispatch`): missions out, the fleet followed, the passes re-timed.

    d = Dispatcher(plan, "alpha", key, connect=["tcp/127.0.0.1:7447"], sim=True, out=run_dir)
    d.deliver()              # every vehicle's behaviour set, each acknowledged (request/reply)
    d.run()                  # DEPLOY all together; follow; re-time; detect losses; until the end

- delivery: one signed `fleetplan.mission/1` per vehicle through its `mission` queryable, all in
  parallel, repeated until each vehicle's signed acknowledgement says ok;
- synchronised start: DEPLOY to the whole fleet only once every vehicle has acknowledged;
- following: `nav` and `status` of every vehicle, liveliness tokens (a token gone = the vehicle
  lost: reported with its grid points not yet measured and the extra ship pass to recover them),
  silence on `nav` (a muted vehicle) and its return;
- re-timing: the ship's reports against the planned track give its lateness; when the lateness
  at the next pass differs from that pass's current timing by more than `retime_threshold_s`,
  and its run-in is still ahead, the plan is re-timed (`fleetplan.timing.retime`) and a RETIME
  goes to the fleet (JSON with the 24-byte compact frame for the acoustic link inside it);
- fleet-wide HOLD / RESUME / ABORT / RETURN (`command()`).

In a dry run the simulator calls its `tick` queryable every second of sim time (the dispatcher
then works in sim time, deterministically); live, it ticks itself at 1 Hz on the wall clock
and takes the ship's position from `ship/nav`. A status log (`dispatch_log.jsonl`) and, on a
terminal, one line per vehicle.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Rejected, Signer, Verifier, body_bytes
from fleetplan.bus.session import open_session
from fleetplan.fleet import compact
from fleetplan.fleet.retiming import apply_retime, retime_updates, run_in_start
from fleetplan.fleet.wire import Tally, dumps, parse, payload_bytes

SENDER = "dispatcher"
SILENT_S = 15.0
END_LINGER_S = 1.0


def ship_lateness_s(track, t: float, north: float, east: float, heading_deg: float | None = None, *,
                    expected_s: float = 0.0, window_s: float = 120.0) -> float | None:
    """How late the ship is on its planned track: t minus the planned time of the nearest track
    point, or None when none fits. A survey track crosses itself (every pass goes through the
    same centre), so the search keeps to `window_s` about the time the last estimate expects
    (t - expected_s) and to track points whose planned heading is within 45 deg of the ship's."""
    ts = np.asarray(track.t, float)
    t_exp = t - expected_s
    if not len(ts) or t_exp < ts[0] or t_exp > ts[-1]:
        return None
    sel = np.nonzero(np.abs(ts - t_exp) <= window_s)[0]
    if len(sel) < 2:
        return None
    n, e = np.asarray(track.north, float)[sel], np.asarray(track.east, float)[sel]
    an, ae, bn, be = n[:-1], e[:-1], n[1:], e[1:]
    dn, de = bn - an, be - ae
    L2 = dn * dn + de * de
    u = np.clip(((north - an) * dn + (east - ae) * de) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    d = np.hypot(north - (an + u * dn), east - (ae + u * de))
    if heading_deg is not None:
        seg_h = np.degrees(np.arctan2(de, dn))
        off = np.abs((seg_h - heading_deg + 180.0) % 360.0 - 180.0)
        d = np.where((off <= 45.0) | (L2 <= 0), d, np.inf)
    k = int(np.argmin(d))
    if not np.isfinite(d[k]) or d[k] > 100.0:
        return None
    t_plan = ts[sel][k] + u[k] * (ts[sel][k + 1] - ts[sel][k])
    return float(t - t_plan)


def uncovered(plan, name: str, t_lost: float) -> list[dict]:
    """The lost vehicle's grid points it had not yet measured."""
    return [{"pass": g.pass_index, "lane": g.lane, "x": g.x, "y": g.y, "depth": g.depth, "t": g.t}
            for g in plan.grid if g.vehicle == name and g.t >= t_lost]


def extra_passes(plan, points: list[dict]) -> list[dict]:
    """The ship passes that would recover `points`: one per heading, on the lost lane(s)."""
    heading = {p.index: p.heading_deg for p in plan.passes}
    by: dict[float, dict] = {}
    for p in points:
        h = float(heading.get(p["pass"], math.nan))
        rec = by.setdefault(h, {"heading_deg": h, "passes": set(), "lanes": set(), "points": 0,
                                "x_m": [math.inf, -math.inf], "y_m": [math.inf, -math.inf], "depth_m": p["depth"]})
        rec["passes"].add(p["pass"])
        rec["lanes"].add(p["lane"])
        rec["points"] += 1
        rec["x_m"] = [min(rec["x_m"][0], p["x"]), max(rec["x_m"][1], p["x"])]
        rec["y_m"] = [min(rec["y_m"][0], p["y"]), max(rec["y_m"][1], p["y"])]
    out = []
    for h, r in sorted(by.items()):
        out.append({"heading_deg": h, "repeats_passes": sorted(r["passes"]), "lanes": sorted(r["lanes"]),
                    "points": r["points"], "x_m": [round(v, 2) for v in r["x_m"]],
                    "y_m": [round(v, 2) for v in r["y_m"]], "depth_m": r["depth_m"],
                    "note": f"one more ship pass on heading {h:g} deg with a vehicle on lane(s) "
                            f"{', '.join(str(x) for x in sorted(r['lanes']))} at y = "
                            f"{r['y_m'][0]:.1f} .. {r['y_m'][1]:.1f} m"})
    return out


class Dispatcher:
    def __init__(self, plan, fleet: str, key: bytes, *, connect: list[str], mode: str = "client",
                 config_file=None, sim: bool = False, out: Path | None = None, terminal: bool | None = None,
                 retime_threshold_s: float = 4.0, retime_guard_s: float = 15.0, log=None, clock=None) -> None:
        keys.check_name("fleet", fleet)
        self.plan = self.plan0 = plan
        self._run_in_cache: tuple = (None, {})     # (the plan, {pass: its run-in start})
        self.fleet, self.key, self.sim = fleet, key, sim
        self.clock = clock                # live: None (the wall clock against the plan's epoch)
        self.names = [v.name for v in plan.vehicles]
        self.plan_id = f"{plan.epoch.isoformat()}#{len(plan.vehicles)}v{len(plan.passes)}p"
        self.signer = Signer(key, fleet, SENDER)
        self.ack_verifier = Verifier(key, fleet, max_age_s=120.0)
        self.tally = Tally()
        self.lock = threading.RLock()
        self.out = Path(out) if out else None
        self.terminal = sys.stderr.isatty() if terminal is None else terminal
        self.log = log or (lambda text: None)
        self.retime_threshold_s, self.retime_guard_s = retime_threshold_s, retime_guard_s
        self.t = plan.vehicles[0].waypoints[0].t if plan.vehicles and plan.vehicles[0].waypoints else 0.0
        self.acked: dict[str, dict] = {}
        self.ack_ms: dict[str, float] = {}
        self.alive: dict[str, bool] = {}
        self.nav: dict[str, dict] = {}
        self.status: dict[str, dict] = {}
        self.silent: set[str] = set()
        self.lost: list[dict] = []
        self.retimed: list[dict] = []
        self.events: list[dict] = []
        self.lateness: list[tuple[float, float]] = []
        self._refused: set[int] = set()
        self.ready = False
        self.deployed = False
        self.finished = threading.Event()
        self.outbox: list[dict] = []
        self._last_log = -math.inf
        self._last_line = 0.0
        self._logfile = None
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self._logfile = open(self.out / "dispatch_log.jsonl", "a")
        self.session = s = open_session(mode=mode, connect=connect, config_file=config_file)
        self.fleet_pub = s.declare_publisher(keys.fleet_cmd(fleet))
        self._decl = [s.declare_subscriber(keys.all_vehicles(fleet, "nav"), self._on_nav),
                      s.declare_subscriber(keys.all_vehicles(fleet, "status"), self._on_status),
                      s.declare_queryable(keys.dispatcher(fleet, "status"), self._on_status_query),
                      s.liveliness().declare_subscriber(keys.alive(fleet), self._on_alive, history=True)]
        if sim:
            self._decl += [s.declare_queryable(keys.dispatcher(fleet, "tick"), self._on_tick),
                           s.declare_subscriber(keys.sim_clock(fleet), self._on_clock)]
        else:
            self._decl.append(s.declare_subscriber(keys.ship_nav(fleet), self._on_ship))
        self._ship_rows: list[dict] = []
        self._plan_doc = _plan_doc(plan)
        # the whole plan (what re-timing needs aboard) is fetched after the mission, against the
        # digest the signed mission carries; the mission itself holds only the vehicle's part
        self._plan_bytes = json.dumps(self._plan_doc, separators=(",", ":")).encode()
        self._plan_sha = hashlib.sha256(self._plan_bytes).hexdigest()
        self._decl.append(s.declare_queryable(keys.dispatcher(fleet, "plan"), self._on_plan_query))
        # what every mission carries is derived now, not while the fleet waits for its missions
        try:
            self._declination_deg()
            for n in self.names:
                self._mission_body(n)
        except Exception:        # noqa: BLE001 — a plan that cannot make missions fails in deliver()
            self._decl_deg = None

    # -- time and events ----------------------------------------------------------------------
    def now(self) -> float:
        if self.sim:
            return self.t
        if self.clock is not None:
            return self.clock.now()
        return time.time() - self.plan.epoch.timestamp()

    def event(self, what: str, **extra) -> None:
        rec = {"t": round(self.now(), 3), "event": what, **extra}
        self.events.append(rec)
        self.log(f"dispatch: t = {rec['t']:8.1f} s  {what}")
        if self._logfile is not None:
            self._logfile.write(json.dumps(rec, default=str) + "\n")
            self._logfile.flush()

    # -- subscriptions --------------------------------------------------------------------------
    def _on_clock(self, sample) -> None:
        try:
            msg = parse(payload_bytes(sample), expect="fleetplan.clock/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, None)
            return
        with self.lock:
            if not self.deployed:
                self.t = max(self.t, float(msg["t"]))

    def _on_nav(self, sample) -> None:
        try:
            msg = parse(payload_bytes(sample), expect="fleetplan.nav/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, self.now())
            return
        name = keys.name_from_key(str(sample.key_expr))
        if name != msg["name"] or name not in self.names:
            self.tally.add("malformed", f"nav of '{msg['name']}' on {sample.key_expr}", sample.key_expr, self.now())
            return
        with self.lock:
            self.nav[name] = msg
            if name in self.silent:
                self.silent.discard(name)
                self.event(f"{name} rejoined (reports again)", vehicle=name)

    def _on_status(self, sample) -> None:
        try:
            msg = parse(payload_bytes(sample), expect="fleetplan.status/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, self.now())
            return
        with self.lock:
            self.status[msg["name"]] = msg

    def _on_ship(self, sample) -> None:
        try:
            msg = parse(payload_bytes(sample), expect="fleetplan.shipnav/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), sample.key_expr, self.now())
            return
        with self.lock:
            self._ship_rows.append(msg)

    def _on_alive(self, sample) -> None:
        name = keys.name_from_key(str(sample.key_expr))
        if name not in self.names:
            return
        with self.lock:
            if "DELETE" in str(sample.kind):
                self.alive[name] = False
                finished = self.finished.is_set() or self.status.get(name, {}).get("state") in ("done", "aborted")
                if self.deployed and not finished and not any(x["vehicle"] == name for x in self.lost):
                    self._report_lost(name)
            else:
                self.alive[name] = True

    def _report_lost(self, name: str) -> None:
        t = self.now()
        nav = self.nav.get(name, {})
        pts = uncovered(self.plan, name, t)
        rec = {"vehicle": name, "t": round(t, 3), "t_last_report": nav.get("t"),
               "last_position": {k: nav.get(k) for k in ("north", "east", "depth")} if nav else None,
               "uncovered_points": len(pts), "uncovered": pts, "extra_passes": extra_passes(self.plan, pts)}
        self.lost.append(rec)
        self.event(f"{name} LOST (liveliness token gone): {len(pts)} grid points uncovered; "
                   + "; ".join(x["note"] for x in rec["extra_passes"]), vehicle=name,
                   uncovered_points=len(pts), extra_passes=rec["extra_passes"])

    def _on_status_query(self, query) -> None:
        with self.lock:
            doc = self.fleet_status()
        query.reply(query.key_expr, dumps(doc))

    def _on_plan_query(self, query) -> None:
        query.reply(query.key_expr, self._plan_bytes)

    def fleet_status(self) -> dict:
        vehicles = {}
        for n in self.names:
            nav, st = self.nav.get(n, {}), self.status.get(n, {})
            vehicles[n] = {"alive": self.alive.get(n, False), "acked": bool(self.acked.get(n, {}).get("ok")),
                           "state": st.get("state"), "leg": st.get("leg"), "pass": st.get("pass"),
                           "lane": st.get("lane"), "rejected_messages": st.get("rejected_messages"),
                           "t": nav.get("t"), "north": nav.get("north"), "east": nav.get("east"),
                           "depth": nav.get("depth"), "mode": nav.get("mode"), "silent": n in self.silent}
        return {"schema": "fleetplan.fleet/1", "t": float(self.now()), "vehicles": vehicles,
                "lost": [{k: v for k, v in x.items() if k != "uncovered"} for x in self.lost],
                "retimed": self.retimed, "deployed": self.deployed}

    # -- missions -------------------------------------------------------------------------------
    def mission_message(self, name: str) -> dict:
        return {"schema": "fleetplan.mission/1", "vehicle": name, "plan_id": self.plan_id,
                "bhv": self._mission_text(name), "epoch": self.plan0.epoch.isoformat(),
                "origin": {"lat": self.plan0.origin.lat, "lon": self.plan0.origin.lon},
                "plan": brief_plan(self._plan_doc, name), "plan_sha256": self._plan_sha,
                # derived once here, so no agent process has to load and evaluate IGRF (~0.4 s)
                "declination_deg": self._declination_deg()}

    def _mission_text(self, name: str) -> str:
        """The vehicle's `.bhv` text, generated once per plan (~4 ms a vehicle, on every delivery
        attempt otherwise)."""
        from fleetplan.agent.mission import mission_bhv

        cache = getattr(self, "_texts", None)
        if cache is None or cache[0] is not self.plan0:
            cache = self._texts = (self.plan0, {})
        if name not in cache[1]:
            cache[1][name] = mission_bhv(self.plan0, name)
        return cache[1][name]

    def _mission_body(self, name: str, text: str | None = None) -> bytes:
        """The vehicle's mission serialised once (`auth.body_bytes`), to be signed afresh on each
        delivery attempt: the bundled mission's 136 kB took 6 ms to sign as canonical JSON, seven
        of them one after another while the fleet waited."""
        if text is not None:
            return body_bytes(dict(self.mission_message(name), bhv=text))
        cache = getattr(self, "_bodies", None)
        if cache is None or cache[0] is not self.plan0:
            cache = self._bodies = (self.plan0, {})
        if name not in cache[1]:
            cache[1][name] = body_bytes(self.mission_message(name))
        return cache[1][name]

    def _declination_deg(self) -> float:
        if getattr(self, "_decl_deg", None) is None:
            from fleetplan.geomag import declination_deg
            p = self.plan0
            self._decl_deg = float(declination_deg(p.origin.lat, p.origin.lon, p.epoch))
        return self._decl_deg

    def wait_alive(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if all(self.alive.get(n) for n in self.names):
                    return
            time.sleep(0.05)
        missing = [n for n in self.names if not self.alive.get(n)]
        raise TimeoutError(f"no liveliness token from {', '.join(missing)} within {timeout_s:g} s")

    def deliver(self, timeout_s: float = 30.0, texts: dict | None = None) -> dict[str, float]:
        """Every vehicle's mission, in parallel, until each acknowledges; returns ms per vehicle.

        Each attempt signs every pending mission first (one HMAC pass over bytes serialised
        once), then sends all the queries at once, then collects the acknowledgements."""
        texts = texts or {}
        bodies = {n: self._mission_body(n, texts.get(n)) for n in self.names}
        deadline = time.monotonic() + timeout_s
        pending = [n for n in self.names if not self.acked.get(n, {}).get("ok")]
        while pending and time.monotonic() < deadline:
            t0 = time.perf_counter()
            with self.lock:
                signed = {n: self.signer.sign_body(bodies[n], t=self.now()) for n in pending}
                handlers = {n: self.session.get(keys.vehicle(self.fleet, n, "mission"), payload=signed[n],
                                                timeout=5.0)
                            for n in pending}
            for n, h in handlers.items():
                for reply in h:
                    if reply.ok is None:
                        continue
                    try:
                        ack = self.ack_verifier.verify(reply.ok.payload.to_bytes(), self.now(), senders={n})
                        messages.validate(ack, expect="fleetplan.ack/1")
                    except (Rejected, messages.BadMessage, ValueError) as exc:
                        self.tally.add("rejected", f"ack: {exc}", f"mission/{n}", self.now())
                        continue
                    self.acked[n] = ack
                    self.ack_ms[n] = (time.perf_counter() - t0) * 1000.0
                    if not ack["ok"]:
                        self.event(f"{n} refused its mission: {ack['reason']}", vehicle=n)
            pending = [n for n in self.names if not self.acked.get(n, {}).get("ok")]
            if pending:
                time.sleep(0.2)
        if pending:
            raise TimeoutError(f"no acknowledgement from {', '.join(pending)}")
        self.ready = True
        self.event(f"missions delivered and acknowledged by all {len(self.names)} vehicles "
                   f"(slowest {max(self.ack_ms.values()):.1f} ms)")
        return dict(self.ack_ms)

    # -- commands -------------------------------------------------------------------------------
    def command(self, command: str, vehicle: str = "*", *, pass_index: int | None = None,
                delta_s: float | None = None, updates: dict | None = None, t: float | None = None,
                deadlines: dict | None = None, ship_late_s: float | None = None,
                frame: bytes | None = None) -> dict:
        """Sign and send; returns {key, payload} (also queued for the simulator's modem).

        RETIME goes out as an UPDATE of the vehicle's behaviours (`updates`, MOOS style
        "param=value # param=value" per behaviour, and `deadlines`, its loiters' new hand-over
        times) with the re-timing itself (`retime`) and its compact frame: a submerged vehicle
        hears only the frame and derives the same updates aboard (`retiming.retime_updates`);
        `frame`, one fleet-wide frame for all of a re-timing's messages (the ship's modem
        broadcasts it in one slot, where one frame per vehicle would take a slot each)."""
        t = compact.quantise_t(self.now() if t is None else t)
        target = compact.ALL if vehicle == "*" else self.names.index(vehicle)
        seq = self.signer.seq + 1
        if command == "RETIME":
            if frame is None:
                frame = compact.encode(self.key, self.fleet, SENDER, seq, t, "RETIME", target,
                                       pass_index=pass_index, delta_s=delta_s)
            rt = {"pass": pass_index, "delta_s": delta_s, "t_now": t}
            if ship_late_s is not None:
                rt["ship_late_s"] = ship_late_s
            msg = messages.command("UPDATE", vehicle, updates, retime=rt,
                                   deadlines={str(k): round(v, 3) for k, v in (deadlines or {}).items()},
                                   rebuild=updates is None)
        else:
            msg = messages.command(command, vehicle, updates)
            frame = compact.encode(self.key, self.fleet, SENDER, seq, t, command, target) \
                if command in compact.COMMANDS else None
        if frame is not None:
            msg["acoustic"] = frame.hex()
        payload = self.signer.sign(msg, t=t)
        key = keys.fleet_cmd(self.fleet) if vehicle == "*" else keys.vehicle(self.fleet, vehicle, "cmd")
        self.session.put(key, payload)
        item = {"key": key, "payload": payload.decode(), "bytes": len(payload),
                "acoustic_bytes": len(frame) if frame is not None else None}
        self.outbox.append(item)
        return item

    # -- the dispatcher's second ------------------------------------------------------------------
    def tick(self, t: float, ship_rows: list[dict]) -> None:
        self.t = t
        if self.ready and not self.deployed:
            self.command("DEPLOY")
            self.deployed = True
            self.event("DEPLOY: all vehicles acknowledged; synchronised start")
        for r in ship_rows:
            expected = self.lateness[-1][1] if self.lateness else 0.0
            late = ship_lateness_s(self.plan0.ship_track, float(r["t"]), float(r["north"]), float(r["east"]),
                                   float(r["heading_deg"]), expected_s=expected)
            if late is not None:
                self.lateness.append((float(r["t"]), late))
        del self.lateness[:-20]
        if self.deployed:
            self._maybe_retime(t)
            self._watch_silence(t)
        self._status_line(t)

    def _run_in_start(self, pass_index: int) -> float:
        """`run_in_start` of the plan as it stands, kept until the plan is re-timed (asked
        every second for each pass to come: it scans every waypoint of the fleet)."""
        plan, cache = self._run_in_cache
        if plan is not self.plan:
            cache = {}
            self._run_in_cache = (self.plan, cache)
        if pass_index not in cache:
            cache[pass_index] = run_in_start(self.plan, pass_index)
        return cache[pass_index]

    def _maybe_retime(self, t: float) -> None:
        recent = [x for tt, x in self.lateness if tt >= t - 10.0]
        if len(recent) < 5:
            return
        late = float(np.median(recent))
        gates0 = {p.index: p.t_gate for p in self.plan0.passes}
        for p in sorted(self.plan.passes, key=lambda p: p.t_gate):
            if p.t_gate <= t:
                continue
            if t >= self._run_in_start(p.index) - self.retime_guard_s:
                continue              # committed to this pass: the next one is re-timed instead
            shift = p.t_gate - gates0[p.index]
            if abs(late - shift) <= self.retime_threshold_s:
                return
            from fleetplan.errors import UserError
            delta = round(late, 1)
            try:
                self.retime(p.index, delta, ship_late_s=late)
            except UserError as exc:
                if p.index not in self._refused:
                    self._refused.add(p.index)
                    self.event(f"re-timing pass {p.index} by {delta:+.1f} s refused: {exc}")
            return

    def retime(self, pass_index: int, delta_s: float, *, ship_late_s: float | None = None) -> dict:
        """Re-time pass k's gate to `delta_s` after its first planned time (and the passes after
        it), now; each vehicle gets the change as behaviour updates. `UserError` when the
        fleet cannot make it."""
        tq = compact.quantise_t(self.now())
        late = delta_s if ship_late_s is None else ship_late_s
        new = apply_retime(self.plan, self.plan0, t_now=tq, pass_index=pass_index, delta_s=delta_s)
        before, self.plan = self.plan, new
        lost = {x["vehicle"] for x in self.lost}
        frame = compact.encode(self.key, self.fleet, SENDER, self.signer.seq + 1, tq, "RETIME", compact.ALL,
                               pass_index=pass_index, delta_s=delta_s)
        for n in self.names:
            if n in lost:
                continue
            ch = retime_updates(self.plan0, before, new, n, tq)
            self.command("RETIME", n, pass_index=pass_index, delta_s=delta_s, t=tq, ship_late_s=round(late, 2),
                         updates=None if ch is None else ch["updates"],
                         deadlines=None if ch is None else ch["deadlines"], frame=frame)
        rec = {"t": tq, "pass": pass_index, "delta_s": delta_s, "ship_late_s": round(late, 2)}
        self.retimed.append(rec)
        gate0 = next(p.t_gate for p in self.plan0.passes if p.index == pass_index)
        self.event(f"ship {late:+.1f} s on its schedule: pass {pass_index} re-timed to gate "
                   f"{gate0 + delta_s:.1f} s", **rec)
        return rec

    def _watch_silence(self, t: float) -> None:
        lost = {x["vehicle"] for x in self.lost}
        for n in self.names:
            nav = self.nav.get(n)
            if n in lost or nav is None or n in self.silent or nav.get("mode") == "done":
                continue
            if t - float(nav["t"]) > SILENT_S:
                self.silent.add(n)
                self.event(f"{n} silent for {t - float(nav['t']):.0f} s (alive: its token stands)", vehicle=n)

    def _status_line(self, t: float) -> None:
        if t - self._last_log >= 10.0 and self._logfile is not None:
            self._last_log = t
            self._logfile.write(json.dumps({"t": round(t, 3), "status": self.fleet_status()["vehicles"]},
                                           default=str) + "\n")
        if self.terminal and time.monotonic() - self._last_line > 1.0:
            self._last_line = time.monotonic()
            parts = []
            for n in self.names:
                st, nav = self.status.get(n, {}), self.nav.get(n, {})
                mark = "LOST" if any(x["vehicle"] == n for x in self.lost) else \
                    "silent" if n in self.silent else (st.get("state") or "?")
                parts.append(f"{n}:{mark}:L{st.get('leg') or '-'}")
            sys.stderr.write(f"\r[dispatch] t={t:7.0f}s {' '.join(parts)} retimed={len(self.retimed)} "
                             f"lost={len(self.lost)}   ")
            sys.stderr.flush()

    def _on_tick(self, query) -> None:
        try:
            msg = parse(payload_bytes(query), expect="fleetplan.clock/1")
        except (ValueError, messages.BadMessage) as exc:
            self.tally.add("malformed", str(exc), query.key_expr, self.now())
            query.reply_err(str(exc).encode())
            return
        end = bool(msg.get("end"))
        with self.lock:
            self.outbox = []
            rows = [r for r in msg.get("ship", []) if isinstance(r, dict)]
            if not (end and self.finished.is_set()):      # a repeated end tick: the same report again
                self.tick(float(msg["t"]), rows)
            reply = {"ready": self.ready, "commands": self.outbox, "lost": [x["vehicle"] for x in self.lost]}
            if end:
                reply["report"] = self.report()
        query.reply(query.key_expr, dumps(reply))
        if end:
            # only once the reply is out: `run()` returns on `finished` and the session closes;
            # set before the reply, a loaded machine let the close overtake it (the simulator
            # then had no report: no re-timings, the plan as first planned, coverage 0.67)
            self._end_at = time.monotonic()
            self.finished.set()

    def report(self) -> dict:
        return {"plan_id": self.plan_id, "acknowledged_ms": self.ack_ms, "lost": self.lost,
                "retimed": self.retimed, "events": self.events, "tally": self.tally.as_dict(),
                "status": self.fleet_status()}

    # -- life -----------------------------------------------------------------------------------
    def run(self, timeout_s: float | None = None) -> dict:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.finished.is_set():
            if deadline is not None and time.monotonic() > deadline:
                break
            if self.sim:
                self.finished.wait(0.2)
                continue
            time.sleep(1.0)
            with self.lock:
                rows, self._ship_rows = self._ship_rows, []
                self.tick(self.now(), rows)
        if self.sim and self.finished.is_set():
            # the session stays up a moment after the end reply, so it is flushed and a repeated
            # end tick (the simulator asks again when a reply did not arrive) is still answered
            time.sleep(max(0.0, END_LINGER_S - (time.monotonic() - getattr(self, "_end_at", 0.0))))
        if self.terminal:
            sys.stderr.write("\n")
        rep = self.report()
        if self.out is not None:
            (self.out / "dispatch.json").write_text(json.dumps(rep, indent=1, default=str) + "\n")
        return rep

    def close(self) -> None:
        try:
            if self._logfile is not None:
                self._logfile.close()
            self.session.close()
        except Exception:
            pass


def brief_plan(doc: dict, name: str) -> dict:
    """plan.json's object cut to what one vehicle's agent needs to fly its mission: its own
    waypoints, the passes, the ship's transponders, the fleet's limits (no grid)."""
    out = {k: v for k, v in doc.items() if k not in ("grid", "summary", "vehicles", "ship")}
    ship = dict(doc.get("ship", {}))
    ship["track"] = ship.get("track", [])[:2]
    # the others keep their names and end points only: a mission is generated knowing it is one
    # of a formation (a formation's loiters are staged differently from a lone vehicle's)
    vehicles = [v if v["name"] == name else dict(v, waypoints=v["waypoints"][:1] + v["waypoints"][-1:])
                for v in doc["vehicles"]]
    out.update(ship=ship, grid=[], summary={}, vehicles=vehicles)
    return out


def _plan_doc(plan) -> dict:
    """plan.json's JSON object of a Plan (as write_plan writes it)."""
    import tempfile

    from fleetplan.plan import write_plan
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "plan.json"
        write_plan(p, plan)
        return json.loads(p.read_text())
