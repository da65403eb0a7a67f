"""A MAVLink vehicle inside the simulator's world: the vehicle side of `fleetplan sim --mavlink NAME=DEVICE`.

    wv = WorldMavlinkVehicle(plan, "auv2", "udpin:127.0.0.1:14562", agent_for=make_agent, clock=sim_clock)
    wv.start()                 # the link thread: heartbeat, mission protocol, commands, telemetry
    ...                        # each world tick: wv.step(world.t) (the autopilot flies the vehicle)
    wv.close()

The vehicle is flown the way `fleetplan.mavlink.mixed` flies one in process: sim_stub's
dynamics and sensors, the native vehicle's navigation filter (standing in for the autopilot's
EKF) and controllers, and an autopilot's guidance (`CommandedAutopilot`, the guidance of
fleetplan.mavlink.autopilot) over the mission **as uploaded over MAVLink**, obeying MAVLink
commands: arm, MISSION_START, DO_CHANGE_SPEED (the bridge's schedule keeper),
DO_PAUSE_CONTINUE, SURFACE mode, MISSION_SET_CURRENT. It heartbeats as
MAV_TYPE_SUBMARINE / MAV_AUTOPILOT_ARDUPILOTMEGA with ArduSub's mode numbers and reports its
filter's estimate (as ArduSub reports its EKF's) in GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD,
SCALED_PRESSURE2 and MISSION_CURRENT, plus STATUSTEXT on events.

Time: the vehicle lives in the simulator's time. Telemetry is due by sim time (ArduSub's rates:
HEARTBEAT 1 Hz, ATTITUDE 10 Hz, GLOBAL_POSITION_INT and VFR_HUD 4 Hz, pressure and
MISSION_CURRENT 1 Hz) and at least once a wall second, so a bridge keeps seeing heartbeats
while the world waits (for the fleet to be ready, or for a loss to be noticed);
`time_boot_ms` counts sim time. The link runs on its own thread; the world steps the vehicle
without waiting for its bridge, except once a second of sim time (`sync_all`: a TIMESYNC
handshake around a fresh position fix, the only fixes sent once the run is on), so the commands
a bridge sends arrive at the same sim times in every run.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import fleetplan.mavlink  # noqa: F401  (MAVLink 2 before pymavlink loads)
from pymavlink import mavutil

from fleetplan.geodesy import ned_to_geodetic
from fleetplan.mavlink.autopilot import AutopilotGuidance, mission_targets
from fleetplan.mavlink.vehicle import P_SURFACE_HPA, RATES_HZ, RHO_G, SUB_MODES, Limits, MissionServer

mav = mavutil.mavlink
WALL_MIN_PERIOD_S = 1.0       # every stream at least this often in wall time


class CommandedAutopilot(AutopilotGuidance):
    """The autopilot's guidance over the mission it holds, engaged only when armed in AUTO
    and not paused; speed from the mission's DO_CHANGE_SPEED items and from commands (no
    schedule keeper of its own: the bridge keeps the schedule, as it would a real vehicle's)."""

    def __init__(self, plan, name: str, *, cruise_mps: float = 1.0) -> None:
        super().__init__(plan, name, keep_schedule=False, cruise_mps=cruise_mps, items=[])
        self.cruise_mps = cruise_mps
        self.armed = False
        self.mode = SUB_MODES["MANUAL"]
        self.paused = False
        self.started = False

    @property
    def flying(self) -> bool:
        return self.armed and self.mode == SUB_MODES["AUTO"] and not self.paused

    @property
    def complete(self) -> bool:
        return self.started and self.bb.get("MISSION") == "complete"

    def load(self, items) -> None:
        """A new mission. In flight the item number carries on (ArduPilot's behaviour) until a
        MISSION_SET_CURRENT says where to resume; otherwise it starts over."""
        self.items = list(items)
        self.targets = mission_targets(self.items, self.origin)
        self._hold_until = None
        if self.started:
            self.seq = max(1, min(self.seq, len(self.targets) - 1))
        else:
            self.seq, self._prev, self.speed = 1, None, self.cruise_mps

    def set_current(self, seq: int) -> None:
        self.seq = max(1, int(seq))
        self._prev = None          # from where it is now to the new item, as ArduPilot flies it
        self._hold_until = None

    def start(self, first: int = 0) -> bool:
        if sum(1 for t in self.targets if t[1] is not None) < 1:
            return False
        if first > 0:
            self.set_current(first)
        self.mode, self.paused, self.started = SUB_MODES["AUTO"], False, True
        return True

    def step(self, now: float):
        self.bb.time_s = now
        if self.mode == SUB_MODES["SURFACE"]:
            return self._decision(now, allstop="surfacing")     # motor off: the vehicle floats up
        if not self.flying:
            return self._decision(now, allstop="not armed in AUTO" if not self.armed or self.mode !=
                                  SUB_MODES["AUTO"] else "paused")
        return super().step(now)


@dataclass
class LinkTally:
    received: int = 0
    sent: int = 0
    commands: int = 0
    speed_commands: int = 0
    uploads: int = 0


class WorldMavlinkVehicle:
    """One vehicle of the world on one MAVLink connection (the vehicle side: `udpin:`, `tcpin:`)."""

    def __init__(self, plan, name: str, device: str, *, agent, clock, system: int = 1,
                 cruise_mps: float = 1.0, log=None) -> None:
        self.plan, self.name, self.device = plan, name, device
        self.clock = clock                  # the world's SimClock (read only here)
        self.system, self.component = system, 1
        self.log = log or (lambda text: None)
        self.guidance = CommandedAutopilot(plan, name, cruise_mps=cruise_mps)
        self.agent = agent(self.guidance)   # fleetplan.agent.agent.Agent with this helm
        self.conn = mavutil.mavlink_connection(device, source_system=system, source_component=1)
        self.server = MissionServer(self._send, on_change=self._mission_changed)
        self.lock = threading.RLock()       # the world's thread steps, the link's thread handles
        self._send_lock = threading.Lock()
        self.silent = threading.Event()     # set: the vehicle is gone (a `lose` fault)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t_boot = clock.now()
        self._next_sim = {k: -math.inf for k in RATES_HZ}
        self._next_wall = {k: 0.0 for k in RATES_HZ}
        self._last_seq_reported = -1
        self._reported_seq = 1
        self._was_complete = False
        self.link_tally = LinkTally()
        self.tally: dict = {}               # the bus's tally is the bridge's (another process)
        self.retimed: list = []
        self.profile: dict = {}
        self.mav_events: list[tuple[float, str]] = []
        self.t_started: float | None = None
        self.start_acked = False
        # lockstep with the bridge (see `sync`): position fixes only from the world's thread
        self.world_fixes = False
        self._ts = threading.Condition(threading.Lock())
        self._ts_replies: dict[int, int] = {}
        self._ts_next = 1
        self.syncs = 0

    # -- the record `write_run` reads (as fleetplan.fleet.sim_node.AgentRecord) -------------------
    @property
    def done(self) -> bool:
        return self.agent.done

    @property
    def events(self):
        return sorted(self.agent.events + self.mav_events, key=lambda e: e[0])

    @property
    def filter(self):
        return self.agent.filter

    def nav_table(self):
        return self.agent.nav_table()

    def helm_table(self):
        return self.agent.helm_table()

    def record(self) -> dict:
        """What summary.json says of the link."""
        return {"device": self.device, "items_held": len(self.server.items), "uploads": self.link_tally.uploads,
                "commands": self.link_tally.commands, "speed_commands": self.link_tally.speed_commands,
                "messages_received": self.link_tally.received, "messages_sent": self.link_tally.sent,
                "t_mission_start": self.t_started, "syncs": self.syncs}

    # -- sending ----------------------------------------------------------------------------------
    def _send(self, name: str, *args) -> None:
        if self.silent.is_set():
            return
        with self._send_lock:
            try:
                getattr(self.conn.mav, f"{name}_send")(*args)
                self.link_tally.sent += 1
            except OSError:
                pass      # no peer yet (udpin), or it went away: a lost message

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        self.mav_events.append((self.clock.now(), f"mavlink: {text}"))
        self._send("statustext", severity, text.encode()[:50])

    # -- the vehicle's side of the protocol (link thread, under self.lock) -------------------------
    def _mission_changed(self) -> None:
        g = self.guidance
        g.load(self.server.items)
        self.link_tally.uploads += 1
        n = max(len(self.server.items) - 1, 0)
        self.statustext(f"Mission: {n} items" if self.server.items else "Mission cleared")

    def _command(self, msg) -> None:
        g, cmd, result = self.guidance, msg.command, mav.MAV_RESULT_ACCEPTED
        self.link_tally.commands += 1
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            g.armed = msg.param1 > 0.5
            self.statustext("Armed" if g.armed else "Disarmed")
        elif cmd == mav.MAV_CMD_MISSION_START:
            if not g.armed or not g.start(int(msg.param1)):
                result = mav.MAV_RESULT_DENIED
            else:
                if self.t_started is None:
                    self.t_started = self.clock.now()
                self.statustext("Mission started")
                self._send("command_ack", cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
                self.start_acked = True     # the world may go on: the ACK is ahead of what it sends next
                return
        elif cmd == mav.MAV_CMD_DO_SET_MODE:
            g.mode = int(msg.param2)
        elif cmd == mav.MAV_CMD_DO_CHANGE_SPEED:
            if msg.param2 > 0:
                g.speed = min(float(msg.param2), Limits().max_speed_mps)   # ArduSub WPNAV_SPEED_MAX-like cap
                g.keeper_speed = None
                self.link_tally.speed_commands += 1
        elif cmd == mav.MAV_CMD_DO_PAUSE_CONTINUE:
            g.paused = msg.param1 < 0.5
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
        self._send("command_ack", cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def handle(self, msg) -> None:
        kind = msg.get_type()
        if kind in ("BAD_DATA", "HEARTBEAT"):
            return
        if kind == "TIMESYNC":
            if msg.tc1 != 0:           # a ground station's answer to our request
                with self._ts:
                    self._ts_replies[int(msg.ts1)] = int(msg.tc1)
                    self._ts.notify_all()
            return
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, self.system):
            return
        self.link_tally.received += 1
        with self.lock:
            if kind.startswith("MISSION_") and kind not in ("MISSION_SET_CURRENT", "MISSION_ACK"):
                self.server.handle(msg, time.monotonic())
            elif kind == "MISSION_SET_CURRENT":
                if 0 <= msg.seq < len(self.guidance.targets):
                    self.guidance.set_current(msg.seq)
            elif kind == "COMMAND_LONG":
                self._command(msg)
            elif kind == "SET_MODE":
                self.guidance.mode = int(msg.custom_mode)

    # -- telemetry (link thread) --------------------------------------------------------------------
    def _due(self, key: str, t_sim: float, wall: float) -> bool:
        if t_sim >= self._next_sim[key] or wall >= self._next_wall[key]:
            period = 1.0 / RATES_HZ[key]
            self._next_sim[key] = max(self._next_sim[key] + period, t_sim) if self._next_sim[key] > -math.inf \
                else t_sim + period
            self._next_wall[key] = wall + WALL_MIN_PERIOD_S
            return True
        return False

    def _snapshot(self):
        with self.lock:
            g, a = self.guidance, self.agent
            est = a.estimate()
            if est is None:
                return None
            return {"north": est.north_m, "east": est.east_m, "depth": float(getattr(a, "_depth_m", est.depth_m)),
                    "heading_deg": est.heading_deg, "speed": est.speed_mps, "pitch": float(getattr(a, "_pitch", 0.0)),
                    "yaw_rate": float(getattr(a, "_yaw_rate", 0.0)), "seq": self._reported_seq,
                    "total": len(g.targets), "complete": g.complete or a.done, "armed": g.armed, "mode": g.mode,
                    "paused": g.paused, "started": g.started}

    def telemetry(self) -> None:
        # snapshot and send under one lock: nothing stale goes out after the world's sync messages
        with self.lock:
            self._telemetry()

    def _telemetry(self, *, fix: bool | None = None) -> None:
        t_sim, wall = self.clock.now(), time.monotonic()
        boot_ms = int(max(t_sim - self._t_boot, 0.0) * 1000) & 0xFFFFFFFF
        g = self.guidance
        if fix or self._due("heartbeat", t_sim, wall):
            base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if g.armed else 0)
            self._send("heartbeat", mav.MAV_TYPE_SUBMARINE, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, g.mode,
                       mav.MAV_STATE_ACTIVE if g.armed else mav.MAV_STATE_STANDBY)
        s = self._snapshot()
        if s is None:
            return
        hd = math.radians(s["heading_deg"])
        if self._due("attitude", t_sim, wall):
            self._send("attitude", boot_ms, 0.0, s["pitch"], (hd + math.pi) % (2 * math.pi) - math.pi,
                       0.0, 0.0, s["yaw_rate"])
        send_fix = fix if fix is not None else (not self.world_fixes and self._due("position", t_sim, wall))
        if send_fix:
            lat, lon = ned_to_geodetic(s["north"], s["east"], self.plan.origin)
            vn, ve = s["speed"] * math.cos(hd), s["speed"] * math.sin(hd)
            self._send("global_position_int", boot_ms, int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)),
                       int(-s["depth"] * 1000), int(-s["depth"] * 1000), int(vn * 100), int(ve * 100), 0,
                       int(round(s["heading_deg"] * 100)) % 36000)
        if self._due("vfr_hud", t_sim, wall):
            self._send("vfr_hud", s["speed"], s["speed"], int(s["heading_deg"]) % 360, 0, -s["depth"], 0.0)
        if self._due("pressure", t_sim, wall):
            self._send("scaled_pressure2", boot_ms, P_SURFACE_HPA + s["depth"] * RHO_G / 100.0, 0.0, 1200)
        total = s["total"]
        seq = min(s["seq"], max(total - 1, 0))
        if fix or self._due("mission_current", t_sim, wall) or seq != self._last_seq_reported:
            self._last_seq_reported = seq
            state = (mav.MISSION_STATE_NO_MISSION if total == 0 else mav.MISSION_STATE_COMPLETE if s["complete"]
                     else mav.MISSION_STATE_PAUSED if s["paused"] and s["started"] else mav.MISSION_STATE_ACTIVE
                     if s["mode"] == SUB_MODES["AUTO"] and s["armed"] else mav.MISSION_STATE_NOT_STARTED)
            self._send("mission_current", seq, max(total - 1, 0), state, 0)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.005)
            except OSError:
                msg = None
            while msg is not None and not self._stop.is_set():
                if not self.silent.is_set():
                    self.handle(msg)
                try:
                    msg = self.conn.recv_match(blocking=False)
                except OSError:
                    msg = None
            if self.silent.is_set():
                continue
            with self.lock:
                self.server.tick(time.monotonic())
            try:
                self.telemetry()
            except Exception as exc:     # a bad value must not end the vehicle's link
                self.log(f"sim: {self.name}: telemetry: {type(exc).__name__}: {exc}")

    # -- the world's side ----------------------------------------------------------------------------
    def start(self) -> "WorldMavlinkVehicle":
        self._thread = threading.Thread(target=self._run, name=f"mavlink-vehicle-{self.name}", daemon=True)
        self._thread.start()
        return self

    def step(self) -> None:
        """One world tick: the autopilot's guidance, filter and controllers (the world's thread)."""
        with self.lock:
            g = self.guidance
            prev = g.seq
            self.agent.step()
            self._reported_seq = g.seq
            if g.started and g.seq != prev and not g.complete:
                self.statustext(f"Reached command #{prev}")
            if g.complete and not self._was_complete:
                self._was_complete = True
                self.statustext("Mission complete")

    def _request(self, *, fix: bool) -> int:
        """A TIMESYNC request (its ts1); with `fix`, a fresh HEARTBEAT, MISSION_CURRENT and
        GLOBAL_POSITION_INT go first."""
        with self.lock:
            if fix:
                self._telemetry(fix=True)
            ts1 = self._ts_next
            self._ts_next += 1
            self._send("timesync", 0, ts1)
        return ts1

    def _answer(self, ts1: int, until: float) -> int | None:
        """The ground station's time (ns) in its answer to request `ts1`, waiting until `until`."""
        with self._ts:
            while ts1 not in self._ts_replies and time.monotonic() < until:
                self._ts.wait(max(until - time.monotonic(), 0.0))
            return self._ts_replies.pop(ts1, None)

    def sync(self, timeout_s: float = 2.0) -> bool:
        """This vehicle's lockstep second with its bridge (see `sync_all`)."""
        return sync_all([self], timeout_s)[0]

    def lose(self) -> None:
        """The vehicle is gone: no more heartbeats, nothing answered."""
        self.silent.set()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self.conn.close()
        except Exception:
            pass


def sync_all(vehicles, timeout_s: float = 2.0) -> list[bool]:
    """The world's second with every MAVLink vehicle's bridge, in sim time as the native lockstep is.

    A ground station answers TIMESYNC with its own time and, reading its link in order, only
    after what came before it. So: a TIMESYNC to each bridge until its answer shows the
    simulator's time (it has the clock); then a fresh fix and a second TIMESYNC, whose answer
    means the fix was read at this time and any speed command it caused has arrived. The world
    then steps on, and each vehicle gets its commands at the same sim times in every run,
    whatever the machine's load. Requests go to all vehicles before any answer is awaited.
    False for a vehicle whose bridge did not answer within `timeout_s` (wall)."""
    deadline = time.monotonic() + timeout_s
    ok = [not v.silent.is_set() for v in vehicles]
    targets = [int(v.clock.now() * 1e9) - 1_000_000 for v in vehicles]
    for fix in (False, True):
        pending = {i: vehicles[i]._request(fix=fix) for i in range(len(vehicles)) if ok[i]}
        while pending and time.monotonic() < deadline:
            retry = min(deadline, time.monotonic() + 0.05)
            for i, ts1 in list(pending.items()):
                tc1 = vehicles[i]._answer(ts1, retry)
                if tc1 is not None and tc1 >= targets[i]:
                    del pending[i]
                else:       # its clock not there yet, or the request or its answer lost: again
                    pending[i] = vehicles[i]._request(fix=fix)
        for i in pending:
            ok[i] = False
    for v, good in zip(vehicles, ok):
        v.syncs += good
        with v._ts:
            v._ts_replies.clear()
    return ok
