"""A simulated MAVLink vehicle: an ArduSub-like submarine for dry runs, tests and rehearsals.

It heartbeats as MAV_TYPE_SUBMARINE / MAV_AUTOPILOT_ARDUPILOTMEGA with ArduSub's mode numbers,
serves the vehicle side of the mission protocol (`MissionServer`), streams telemetry at
ArduSub's usual rates (HEARTBEAT 1 Hz, ATTITUDE 10 Hz, GLOBAL_POSITION_INT and VFR_HUD 4 Hz,
SCALED_PRESSURE2 and MISSION_CURRENT 1 Hz, STATUSTEXT on events), and once armed in AUTO flies
its mission with simple kinematics (`step`): turn-rate and acceleration limits, a straight
glide to each waypoint's depth, a waypoint reached inside its acceptance radius or once passed.

    serve_mavlink_vehicle("udpin:127.0.0.1:14560", start=(lat, lon), time_scale=10.0, stop=event)

Not a model of ArduSub's controllers or of a vehicle's hydrodynamics (sim_stub has those for
native agents); enough to check the mission protocol, telemetry and a mixed fleet's timing.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

import fleetplan.mavlink  # noqa: F401
from pymavlink import mavutil

from fleetplan.geodesy import Origin, geodetic_to_ned, ned_to_geodetic
from fleetplan.mavlink.mission_items import (MAV_MISSION_TYPE_MISSION, WireItem, from_message,
                                             legacy_xy)

mav = mavutil.mavlink
SUB_MODES = {name: num for num, name in mavutil.mode_mapping_sub.items()}
RHO_G = 1000.0 * 9.80665          # fresh water (ArduSub BARO_SPEC_GRAV 1.0), Pa per m
P_SURFACE_HPA = 1013.25


# --------------------------------------------------------------------------- mission server
class MissionServer:
    """The vehicle side of the mission protocol (MAVLink mission microservice).

    Keeps the mission it holds until a new upload completes (the MAVLink specification's
    behaviour; `partial_writes=True` stores items as they arrive, as ArduPilot does, so an
    interrupted upload leaves the first part). Re-requests an item that does not come within
    `request_timeout_s`, and gives up after `max_rerequests`."""

    def __init__(self, send: Callable, *, capacity: int = 700, request_timeout_s: float = 0.5,
                 max_rerequests: int = 8, partial_writes: bool = False, legacy_requests: bool = False,
                 on_change: Callable | None = None) -> None:
        self.send = send
        self.capacity = capacity
        self.request_timeout_s = request_timeout_s
        self.max_rerequests = max_rerequests
        self.partial_writes = partial_writes
        self.legacy_requests = legacy_requests
        self.on_change = on_change or (lambda: None)
        self.items: list[WireItem] = []
        self.uploads_completed = 0
        self._rx: dict | None = None      # upload in progress: count, expect, items, peer, t, tries
        self._last_peer = None            # who completed the last upload

    # hooks a fault-injecting vehicle overrides
    def accept_count(self, count: int) -> int:
        """MAV_MISSION_ACCEPTED to go ahead, else the result to refuse with."""
        return mav.MAV_MISSION_ACCEPTED if count <= self.capacity else mav.MAV_MISSION_NO_SPACE

    def accept_item(self, item: WireItem) -> int:
        if item.frame not in (0, 2, 3, 5, 6, 10, 11):
            return mav.MAV_MISSION_UNSUPPORTED_FRAME
        return mav.MAV_MISSION_ACCEPTED

    def request(self, peer: tuple[int, int], seq: int) -> None:
        name = "mission_request" if self.legacy_requests else "mission_request_int"
        self.send(name, peer[0], peer[1], seq, MAV_MISSION_TYPE_MISSION)

    # protocol
    def _ack(self, peer, result: int) -> None:
        self.send("mission_ack", peer[0], peer[1], result, MAV_MISSION_TYPE_MISSION)

    @property
    def receiving(self) -> bool:
        return self._rx is not None

    def handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if getattr(msg, "mission_type", 0) != MAV_MISSION_TYPE_MISSION:
            if kind in ("MISSION_COUNT", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL"):
                self._ack((msg.get_srcSystem(), msg.get_srcComponent()), mav.MAV_MISSION_UNSUPPORTED)
            return
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "MISSION_COUNT":
            result = self.accept_count(msg.count)
            if result != mav.MAV_MISSION_ACCEPTED:
                self._rx = None
                self._ack(peer, result)
                return
            if msg.count == 0:
                self._commit([])
                self._ack(peer, mav.MAV_MISSION_ACCEPTED)
                return
            self._rx = {"count": msg.count, "expect": 0, "items": [], "peer": peer, "t": now, "tries": 0}
            if self.partial_writes:
                self.items = []
            self.request(peer, 0)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            rx = self._rx
            if rx is None:
                # the last item again after a completed upload: our ACK was lost, say it again
                if self.items and self._last_peer == peer and msg.seq == len(self.items) - 1:
                    self._ack(peer, mav.MAV_MISSION_ACCEPTED)
                return
            if msg.seq != rx["expect"]:
                if msg.seq < rx["expect"]:     # a duplicate: our request was lost, ask again
                    self.request(peer, rx["expect"])
                return
            item = from_message(msg)
            result = self.accept_item(item)
            if result != mav.MAV_MISSION_ACCEPTED:
                self._rx = None
                self._ack(peer, result)
                return
            rx["items"].append(item)
            if self.partial_writes:
                self.items = list(rx["items"])
            rx["expect"] += 1
            rx["t"], rx["tries"] = now, 0
            if rx["expect"] == rx["count"]:
                self._rx = None
                self._last_peer = peer
                self._commit(rx["items"])
                self._ack(peer, mav.MAV_MISSION_ACCEPTED)
            else:
                self.request(peer, rx["expect"])
        elif kind == "MISSION_REQUEST_LIST":
            self.send("mission_count", peer[0], peer[1], len(self.items), MAV_MISSION_TYPE_MISSION)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 <= msg.seq < len(self.items):
                self.send_item(peer, self.items[msg.seq], legacy=kind == "MISSION_REQUEST")
            else:
                self._ack(peer, mav.MAV_MISSION_INVALID_SEQUENCE)
        elif kind == "MISSION_CLEAR_ALL":
            self._rx = None
            self._commit([])
            self._ack(peer, mav.MAV_MISSION_ACCEPTED)

    def send_item(self, peer, it: WireItem, *, legacy: bool) -> None:
        if legacy:
            x, y = legacy_xy(it)
            self.send("mission_item", peer[0], peer[1], it.seq, it.frame, it.command, it.current,
                      it.autocontinue, *it.params, x, y, it.z, MAV_MISSION_TYPE_MISSION)
        else:
            self.send("mission_item_int", peer[0], peer[1], it.seq, it.frame, it.command, it.current,
                      it.autocontinue, *it.params, it.x, it.y, it.z, MAV_MISSION_TYPE_MISSION)

    def tick(self, now: float) -> None:
        rx = self._rx
        if rx is None or now - rx["t"] < self.request_timeout_s:
            return
        rx["tries"] += 1
        rx["t"] = now
        if rx["tries"] > self.max_rerequests:
            self._rx = None        # the ground station went away; a partial upload is not a mission
            if not self.partial_writes:
                return
            self.on_change()
            return
        self.request(rx["peer"], rx["expect"])

    def _commit(self, items: list[WireItem]) -> None:
        self.items = list(items)
        self.uploads_completed += 1
        self.on_change()


# --------------------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class Limits:
    cruise_mps: float = 1.0            # before any DO_CHANGE_SPEED (ArduSub WPNAV_SPEED 1 m/s)
    max_speed_mps: float = 2.5
    accel_mps2: float = 0.3
    turn_rate_dps: float = 25.0
    vertical_mps: float = 1.0
    surface_mps: float = 0.5


@dataclass(frozen=True)
class SubState:
    t: float = 0.0
    north: float = 0.0
    east: float = 0.0
    depth: float = 0.0
    heading_rad: float = 0.0
    speed_mps: float = 0.0          # horizontal, through the water = over ground here
    climb_mps: float = 0.0          # up positive
    yaw_rate: float = 0.0
    seq: int = 0                    # mission item being flown (MISSION_CURRENT)
    speed_cmd_mps: float = 1.0
    hold_left_s: float = -1.0       # < 0: not holding at a waypoint
    armed: bool = False
    mode: int = SUB_MODES["MANUAL"]
    paused: bool = False
    done: bool = False


@dataclass(frozen=True)
class Target:
    command: int
    north: float
    east: float
    depth: float
    params: tuple


def mission_targets(items: list[WireItem], origin: Origin) -> list[Target]:
    out = []
    for it in items:
        if it.is_global:
            n, e, _ = geodetic_to_ned(it.lat, it.lon, origin)
            out.append(Target(it.command, float(n), float(e), -float(it.z), it.params))
        else:
            out.append(Target(it.command, 0.0, 0.0, 0.0, it.params))
    return out


def _advance(s: SubState, targets: list[Target]) -> SubState:
    """Run DO items at once; stop at the next NAV item (or the mission's end)."""
    seq = s.seq
    speed = s.speed_cmd_mps
    while seq < len(targets) and targets[seq].command != mav.MAV_CMD_NAV_WAYPOINT:
        tg = targets[seq]
        if tg.command == mav.MAV_CMD_DO_CHANGE_SPEED and tg.params[1] > 0:
            speed = tg.params[1]
        seq += 1
    return replace(s, seq=seq, speed_cmd_mps=speed, done=seq >= len(targets))


def step(s: SubState, targets: list[Target], dt: float, lim: Limits = Limits()) -> SubState:
    """The state `dt` seconds on (a new state; `s` is unchanged)."""
    t = s.t + dt
    mode_auto = s.armed and s.mode == SUB_MODES["AUTO"] and not s.paused
    if s.mode == SUB_MODES["SURFACE"]:
        depth = max(0.0, s.depth - lim.surface_mps * dt)
        speed = max(0.0, s.speed_mps - lim.accel_mps2 * dt)
        return _move(replace(s, t=t, depth=depth, climb_mps=lim.surface_mps if depth > 0 else 0.0),
                     speed, s.heading_rad, dt, lim)
    if not mode_auto or s.done or not targets:
        speed = max(0.0, s.speed_mps - lim.accel_mps2 * dt)
        return _move(replace(s, t=t, climb_mps=0.0), speed, s.heading_rad, dt, lim)
    if s.seq == 0:
        s = replace(s, seq=1)     # seq 0 is home
    s = _advance(s, targets)
    if s.done:
        return replace(s, t=t)
    tg = targets[s.seq]
    if s.hold_left_s >= 0:
        left = s.hold_left_s - dt
        s = replace(s, t=t, hold_left_s=left)
        if left < 0:
            s = _advance(replace(s, seq=s.seq + 1, hold_left_s=-1.0), targets)
        return _move(s, max(0.0, s.speed_mps - lim.accel_mps2 * dt), s.heading_rad, dt, lim)
    dn, de, dz = tg.north - s.north, tg.east - s.east, tg.depth - s.depth
    dh = math.hypot(dn, de)
    d3 = math.hypot(dh, dz)
    radius = tg.params[1] if tg.params[1] > 0 else 1.0
    prev = _previous_nav(targets, s.seq)
    passed = False
    if prev is not None:
        ln, le = tg.north - prev.north, tg.east - prev.east
        passed = (ln * -dn + le * -de) > 0 and math.hypot(ln, le) > 0.5 and dh < 3 * radius
    if d3 <= radius or passed:
        hold = tg.params[0]
        if hold > 0:
            return replace(s, t=t, hold_left_s=hold)
        return replace(_advance(replace(s, seq=s.seq + 1), targets), t=t)
    course = math.atan2(de, dn)
    err = (course - s.heading_rad + math.pi) % (2 * math.pi) - math.pi
    max_turn = math.radians(lim.turn_rate_dps) * dt
    heading = s.heading_rad + max(-max_turn, min(max_turn, err))
    cmd = min(s.speed_cmd_mps, lim.max_speed_mps)
    # slow down for a sharp turn so the turn fits inside the acceptance circle
    if abs(err) > math.radians(60):
        cmd = min(cmd, 0.5)
    dv = max(-lim.accel_mps2 * dt, min(lim.accel_mps2 * dt, cmd - s.speed_mps))
    v3 = s.speed_mps + dv
    # a straight glide: the vertical share of the speed follows the remaining path's slope
    vz = max(-lim.vertical_mps, min(lim.vertical_mps, v3 * dz / d3 if d3 > 0 else 0.0))
    vh = math.sqrt(max(v3 * v3 - vz * vz, 0.0))
    s = replace(s, t=t, depth=max(0.0, s.depth + vz * dt), climb_mps=-vz)
    return _move(s, vh, heading, dt, lim, speed3=v3)


def _previous_nav(targets, seq):
    for k in range(seq - 1, 0, -1):
        if targets[k].command == mav.MAV_CMD_NAV_WAYPOINT:
            return targets[k]
    return None


def _move(s: SubState, speed: float, heading: float, dt: float, lim: Limits, speed3=None) -> SubState:
    yaw_rate = ((heading - s.heading_rad + math.pi) % (2 * math.pi) - math.pi) / dt if dt > 0 else 0.0
    heading = heading % (2 * math.pi)
    return replace(s, north=s.north + speed * math.cos(heading) * dt,
                   east=s.east + speed * math.sin(heading) * dt, heading_rad=heading,
                   speed_mps=speed if speed3 is None else speed3, yaw_rate=yaw_rate)


# --------------------------------------------------------------------------- the vehicle
RATES_HZ = {"heartbeat": 1.0, "attitude": 10.0, "position": 4.0, "vfr_hud": 4.0,
            "pressure": 1.0, "mission_current": 1.0}


class SimulatedSub:
    """One simulated vehicle on one pymavlink connection; `run(stop)` until `stop` is set."""

    def __init__(self, conn, *, start: tuple[float, float] | None = None, time_scale: float = 1.0,
                 limits: Limits = Limits(), system: int = 1, component: int = 1,
                 server_factory=MissionServer, silent: threading.Event | None = None) -> None:
        self.conn = conn
        self.time_scale = float(time_scale)
        self.limits = limits
        self.system, self.component = system, component
        self.start = start
        self.origin = Origin(*start) if start else None
        self.state = SubState(speed_cmd_mps=limits.cruise_mps)
        self.targets: list[Target] = []
        self.server = server_factory(self._send, on_change=self._mission_changed)
        self.silent = silent or threading.Event()   # set: the vehicle stops talking (a dead link)
        self._next = {k: 0.0 for k in RATES_HZ}
        self._boot = time.monotonic()
        self._last_seq_reported = -1
        self._lock = threading.Lock()
        self.peer = (255, 0)
        self.statustexts: list[str] = []

    # sending
    def _send(self, name: str, *args) -> None:
        if self.silent.is_set():
            return
        with self._lock:
            try:
                getattr(self.conn.mav, f"{name}_send")(*args)
            except OSError:
                pass   # udpin with no peer yet, or the peer went away: a lost message

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        self.statustexts.append(text)
        self._send("statustext", severity, text.encode()[:50])

    # mission
    def _mission_changed(self) -> None:
        items = self.server.items
        if items and self.origin is None:
            self.origin = Origin(items[0].lat, items[0].lon) if items[0].is_global else None
        if self.origin is None and items:
            first = next((i for i in items if i.is_global), None)
            if first is not None:
                self.origin = Origin(first.lat, first.lon)
        self.targets = mission_targets(items, self.origin) if self.origin else []
        if self.state.armed and self.state.mode == SUB_MODES["AUTO"]:
            # a new mission in flight: carry on from the same item number (as ArduPilot does)
            # until told where to resume (MISSION_SET_CURRENT)
            self.state = replace(self.state, seq=min(self.state.seq, max(len(items) - 1, 0)), done=False,
                                 hold_left_s=-1.0)
            self.statustext(f"Mission: {max(len(items) - 1, 0)} items" if items else "Mission cleared")
            return
        self.state = replace(self.state, seq=0, done=False, hold_left_s=-1.0,
                             speed_cmd_mps=self.limits.cruise_mps)
        if self.start is None and items and items[0].is_global:
            n, e, _ = geodetic_to_ned(items[0].lat, items[0].lon, self.origin)
            self.state = replace(self.state, north=float(n), east=float(e))
        self.statustext(f"Mission: {max(len(items) - 1, 0)} items" if items else "Mission cleared")

    # commands
    def _command(self, msg) -> None:
        cmd, result = msg.command, mav.MAV_RESULT_ACCEPTED
        s = self.state
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            self.state = replace(s, armed=msg.param1 > 0.5)
            self.statustext("Armed" if msg.param1 > 0.5 else "Disarmed")
        elif cmd == mav.MAV_CMD_MISSION_START:
            if len(self.targets) < 2:
                result = mav.MAV_RESULT_DENIED
            else:
                self.state = replace(s, mode=SUB_MODES["AUTO"], paused=False,
                                     seq=max(1, int(msg.param1)) if s.done or s.seq == 0 else s.seq,
                                     done=False)
                self.statustext("Mission started")
        elif cmd == mav.MAV_CMD_DO_SET_MODE:
            self.state = replace(s, mode=int(msg.param2))
        elif cmd == mav.MAV_CMD_DO_CHANGE_SPEED:
            if msg.param2 > 0:
                self.state = replace(s, speed_cmd_mps=min(float(msg.param2), self.limits.max_speed_mps))
        elif cmd == mav.MAV_CMD_DO_PAUSE_CONTINUE:
            self.state = replace(s, paused=msg.param1 < 0.5)
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
        self._send("command_ack", cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        if kind == "HEARTBEAT":
            if msg.type == mav.MAV_TYPE_GCS:
                if self.peer != (msg.get_srcSystem(), msg.get_srcComponent()):
                    self._next["heartbeat"] = 0.0     # answer a new ground station at once
                self.peer = (msg.get_srcSystem(), msg.get_srcComponent())
            return
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, self.system):
            return
        if kind.startswith("MISSION_") and kind not in ("MISSION_SET_CURRENT", "MISSION_ACK"):
            self.server.handle(msg, now)
        elif kind == "MISSION_SET_CURRENT":
            if 0 <= msg.seq < len(self.targets):
                self.state = replace(self.state, seq=msg.seq, done=False, hold_left_s=-1.0)
        elif kind == "COMMAND_LONG":
            self._command(msg)
        elif kind == "SET_MODE":
            self.state = replace(self.state, mode=int(msg.custom_mode))

    # telemetry
    def _due(self, key: str, now: float) -> bool:
        if now >= self._next[key]:
            self._next[key] = max(self._next[key] + 1.0 / RATES_HZ[key], now)
            return True
        return False

    def telemetry(self, now: float) -> None:
        s = self.state
        boot_ms = int((now - self._boot) * 1000) & 0xFFFFFFFF
        if self._due("heartbeat", now):
            base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
            self._send("heartbeat", mav.MAV_TYPE_SUBMARINE, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, s.mode,
                       mav.MAV_STATE_ACTIVE if s.armed else mav.MAV_STATE_STANDBY)
        if self._due("attitude", now):
            hd = (s.heading_rad + math.pi) % (2 * math.pi) - math.pi
            self._send("attitude", boot_ms, 0.0, 0.0, hd, 0.0, 0.0, s.yaw_rate)
        if self.origin is None:
            return
        if self._due("position", now):
            lat, lon = ned_to_geodetic(s.north, s.east, self.origin)
            vn, ve = s.speed_mps * math.cos(s.heading_rad), s.speed_mps * math.sin(s.heading_rad)
            self._send("global_position_int", boot_ms, int(round(float(lat) * 1e7)),
                       int(round(float(lon) * 1e7)), int(-s.depth * 1000), int(-s.depth * 1000),
                       int(vn * 100), int(ve * 100), int(-s.climb_mps * 100),
                       int(math.degrees(s.heading_rad) * 100) % 36000)
        if self._due("vfr_hud", now):
            self._send("vfr_hud", s.speed_mps, s.speed_mps, int(math.degrees(s.heading_rad)) % 360,
                       0, -s.depth, s.climb_mps)
        if self._due("pressure", now):
            self._send("scaled_pressure2", boot_ms, P_SURFACE_HPA + s.depth * RHO_G / 100.0, 0.0, 1200)
        total = len(self.targets)
        if self._due("mission_current", now) or s.seq != self._last_seq_reported:
            self._last_seq_reported = s.seq
            state = (mav.MISSION_STATE_NO_MISSION if total == 0 else mav.MISSION_STATE_COMPLETE if s.done
                     else mav.MISSION_STATE_PAUSED if s.paused else mav.MISSION_STATE_ACTIVE
                     if s.mode == SUB_MODES["AUTO"] and s.armed else mav.MISSION_STATE_NOT_STARTED)
            self._send("mission_current", min(s.seq, max(total - 1, 0)), max(total - 1, 0), state, 0)

    # the loop
    def run(self, stop: threading.Event, *, tick_s: float = 0.02, clock=None) -> None:
        """Serve until `stop`. The vehicle flies by `clock.now()` when one is given (a dry run's
        simulated time, e.g. following `fleetplan/<fleet>/sim/clock`), else by the wall clock
        times `time_scale`."""
        last = time.monotonic()
        last_sim = clock.now() if clock is not None else None
        was_done = False
        while not stop.is_set():
            now = time.monotonic()
            try:
                msg = self.conn.recv_match(blocking=True, timeout=tick_s)
            except OSError:
                msg = None
            while msg is not None:
                if not self.silent.is_set():
                    self.handle(msg, now)
                try:
                    msg = self.conn.recv_match(blocking=False)
                except OSError:
                    msg = None
            now = time.monotonic()
            self.server.tick(now)
            if clock is not None:
                t_sim = clock.now()
                dt, last_sim = max(0.0, t_sim - last_sim), max(last_sim, t_sim)
            else:
                dt = (now - last) * self.time_scale
            last = now
            prev_seq = self.state.seq
            # sub-steps keep a fast-forwarded vehicle's kinematics at 20 ms resolution
            n = max(1, int(math.ceil(dt / 0.05)))
            for _ in range(n):
                self.state = step(self.state, self.targets, dt / n, self.limits)
            if self.state.seq != prev_seq and prev_seq > 0 and not self.state.done:
                self.statustext(f"Reached command #{prev_seq}")
            if self.state.done and not was_done:
                self.statustext("Mission complete")
            was_done = self.state.done
            self.telemetry(now)


def serve_mavlink_vehicle(device: str, *, start: tuple[float, float] | None = None,
                          time_scale: float = 1.0, stop: threading.Event | None = None,
                          system: int = 1, limits: Limits = Limits(), server_factory=MissionServer,
                          silent: threading.Event | None = None, ready: Callable | None = None,
                          clock=None) -> SimulatedSub:
    """Run a simulated vehicle on `device` (e.g. `udpin:127.0.0.1:14560`) until `stop` is set.

    `start` is its (lat, lon) before a mission arrives (else the uploaded home, seq 0);
    `time_scale` > 1 flies faster than real time (telemetry rates stay in wall time); a `clock`
    (anything with `now()` in seconds) drives it instead, e.g. a dry run's simulated time.
    `ready(sub)` is called once the connection is open."""
    conn = mavutil.mavlink_connection(device, source_system=system, source_component=1)
    sub = SimulatedSub(conn, start=start, time_scale=time_scale, limits=limits, system=system,
                       server_factory=server_factory, silent=silent)
    stop = stop or threading.Event()
    if ready:
        ready(sub)
    try:
        sub.run(stop, clock=clock)
    finally:
        conn.close()
    return sub


def fly(items: list[WireItem], *, t0: float = 0.0, dt: float = 0.05, limits: Limits = Limits(),
        t_max: float | None = None, sample_s: float = 0.5, speed_at=None) -> dict:
    """Fly a mission headless (no link) from its home, armed in AUTO from time `t0`: the true
    track as truth.csv's columns (`t, north_m, east_m, depth_m, heading_deg, speed_mps`) about
    the mission's home, until the mission completes or `t_max`.

    `speed_at(t, state) -> m/s or None` stands in for speed commands sent during the flight
    (MAV_CMD_DO_CHANGE_SPEED), e.g. from a schedule keeper."""
    origin = Origin(items[0].lat, items[0].lon)
    targets = mission_targets(items, origin)
    s = SubState(t=t0, armed=True, mode=SUB_MODES["AUTO"], speed_cmd_mps=limits.cruise_mps)
    rows = []
    next_sample = t0
    t_end = t_max if t_max is not None else math.inf
    while not s.done and s.t < t_end:
        if speed_at is not None:
            v = speed_at(s.t, s)
            if v is not None:
                s = replace(s, speed_cmd_mps=v)
        s = step(s, targets, dt, limits)
        if s.t >= next_sample:
            rows.append((s.t, s.north, s.east, s.depth, math.degrees(s.heading_rad) % 360.0, s.speed_mps))
            next_sample += sample_s
    cols = ("t", "north_m", "east_m", "depth_m", "heading_deg", "speed_mps")
    arr = np.array(rows, float).reshape(-1, len(cols))
    return {"origin": origin, **{c: arr[:, i] for i, c in enumerate(cols)}}
