"""A MAVLink vehicle's telemetry as the fleet's nav and status reports (fleetplan.nav/1, status/1).

`fold(view, msg, now)` is the pure part: each HEARTBEAT, GLOBAL_POSITION_INT, ATTITUDE,
VFR_HUD, SCALED_PRESSURE(2), MISSION_CURRENT and STATUSTEXT updates a `VehicleView` (a new
one). `nav_message` / `status_message` turn a view into the fleet's reports in the plan's local
frame, with the plan leg, pass and lane of the mission item being flown.

`TelemetryPublisher` is the shell: it reads the link, publishes signed reports on
`fleetplan/<fleet>/vehicle/<name>/{nav,status}` and holds the liveliness token
`fleetplan/<fleet>/alive/<name>` while heartbeats arrive. A vehicle silent for
`lost_after_s` (3 s: three missed 1 Hz heartbeats) is reported `lost` and its token dropped,
as a native agent's goes when its session ends; heartbeats coming back restore both.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

from fleetplan.bus import keys, messages
from fleetplan.geodesy import Origin, geodetic_to_ned
from fleetplan.mavlink.link import Link, LinkError, mav
from fleetplan.mavlink.mission_items import WireItem
from fleetplan.mavlink.vehicle import P_SURFACE_HPA, RHO_G
from fleetplan.plan import VehiclePlan

TELEMETRY_TYPES = ["HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SCALED_PRESSURE",
                   "SCALED_PRESSURE2", "MISSION_CURRENT", "STATUSTEXT", "TIMESYNC"]
LOST_AFTER_S = 3.0


@dataclass(frozen=True)
class VehicleView:
    last_heartbeat: float | None = None   # monotonic s
    mode: str = "UNKNOWN"
    armed: bool = False
    lat: float | None = None
    lon: float | None = None
    depth: float | None = None            # m, positive down
    depth_source: str = ""
    heading_deg: float | None = None
    speed: float = 0.0
    seq: int = 0
    total: int = 0
    mission_state: int = 0
    text: str = ""
    texts: int = 0
    lost: bool = False


def _mode_name(hb) -> str:
    from pymavlink import mavutil
    try:
        return mavutil.mode_string_v10(hb)
    except Exception:      # an autopilot pymavlink has no table for
        return f"Mode({hb.custom_mode})"


def fold(v: VehicleView, msg, now: float, *, surface_hpa: float = P_SURFACE_HPA,
         rho_g: float = RHO_G) -> VehicleView:
    """The view after one message (depth: GLOBAL_POSITION_INT's relative altitude first, then
    VFR_HUD's altitude, then pressure; heading: GLOBAL_POSITION_INT's, else ATTITUDE's yaw)."""
    k = msg.get_type()
    if k == "HEARTBEAT":
        return replace(v, last_heartbeat=now, mode=_mode_name(msg), lost=False,
                       armed=bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED))
    if k == "GLOBAL_POSITION_INT":
        hd = v.heading_deg if msg.hdg == 65535 else msg.hdg / 100.0
        return replace(v, lat=msg.lat * 1e-7, lon=msg.lon * 1e-7, depth=-msg.relative_alt / 1000.0,
                       depth_source="GLOBAL_POSITION_INT", heading_deg=hd,
                       speed=math.hypot(msg.vx, msg.vy) / 100.0)
    if k == "ATTITUDE":
        if v.depth_source == "GLOBAL_POSITION_INT" and v.heading_deg is not None:
            return v
        return replace(v, heading_deg=math.degrees(msg.yaw) % 360.0)
    if k == "VFR_HUD":
        v = replace(v, speed=float(msg.groundspeed))
        if v.depth_source in ("", "VFR_HUD", "pressure"):
            v = replace(v, depth=max(0.0, -float(msg.alt)), depth_source="VFR_HUD")
        return v
    if k in ("SCALED_PRESSURE", "SCALED_PRESSURE2"):
        if v.depth_source in ("", "pressure"):
            return replace(v, depth=max(0.0, (msg.press_abs - surface_hpa) * 100.0 / rho_g),
                           depth_source="pressure")
        return v
    if k == "MISSION_CURRENT":
        return replace(v, seq=int(msg.seq), total=int(msg.total),
                       mission_state=int(getattr(msg, "mission_state", 0) or 0))
    if k == "STATUSTEXT":
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode(errors="replace")
        return replace(v, text=text.rstrip("\x00"), texts=v.texts + 1)
    return v


def state_of(v: VehicleView, loaded: bool = True) -> str:
    """The fleet's vehicle state, in the native agents' words (fleetplan.fleet.agent_node):
    waiting (no verified mission), ready (loaded, not started), deployed (armed in AUTO),
    hold (armed, paused or in another mode), aborted (surfacing: ABORT, RETURN or a failsafe),
    done (MISSION_CURRENT says complete); and lost (no heartbeat)."""
    if v.lost:
        return "lost"
    if v.mission_state == mav.MISSION_STATE_COMPLETE:
        return "done"
    if v.mode == "SURFACE":
        return "aborted"
    if v.armed and v.mode == "AUTO" and v.mission_state != mav.MISSION_STATE_PAUSED:
        return "deployed"
    if v.armed:
        return "hold"
    return "ready" if loaded else "waiting"


def nav_mode_of(v: VehicleView) -> str:
    """nav `mode` as a native agent reports it: idle, active, allstop or done."""
    state = state_of(v)
    return {"done": "done", "deployed": "active", "hold": "allstop", "aborted": "allstop"}.get(state, "idle")


def plan_waypoint_of(items: list[WireItem], seq: int) -> int | None:
    """Index in the plan of the NAV item at or after mission item `seq` (the one being flown to)."""
    for it in items[seq:]:
        if it.waypoint is not None:
            return it.waypoint
    return None


def leg_of(vehicle: VehiclePlan | None, items: list[WireItem], seq: int):
    """(leg, pass, lane): flying to plan waypoint k is flying the leg that starts at k - 1."""
    if vehicle is None or not items:
        return None, None, None
    k = plan_waypoint_of(items, seq)
    if k is None:       # past the last waypoint
        return vehicle.waypoints[-1].leg, None, None
    w = vehicle.waypoints[max(k - 1, 0)]
    return w.leg, w.pass_index, w.lane


def nav_message(name: str, v: VehicleView, t: float, origin: Origin | None) -> dict | None:
    if v.lat is None or v.depth is None or origin is None:
        return None
    n, e, _ = geodetic_to_ned(v.lat, v.lon, origin)
    return messages.nav(name, float(t), float(n), float(e), float(v.depth),
                        float((v.heading_deg or 0.0) % 360.0), float(v.speed), nav_mode_of(v),
                        source="mavlink", autopilot_mode=v.mode, mission_seq=v.seq)


def status_message(name: str, v: VehicleView, t: float, vehicle: VehiclePlan | None,
                   items: list[WireItem], *, rejected: int = 0, loaded: bool = True,
                   extra: dict | None = None) -> dict:
    leg, pass_index, lane = leg_of(vehicle, items, v.seq)
    return {"schema": "fleetplan.status/1", "name": name, "t": float(t), "state": state_of(v, loaded),
            "leg": leg, "pass": pass_index, "lane": lane, "rejected_messages": int(rejected),
            "source": "mavlink", "autopilot_mode": v.mode, "armed": v.armed, "mission_seq": v.seq,
            "mission_total": v.total, "statustext": v.text, **(extra or {})}


class TelemetryPublisher:
    """Follows one vehicle's link and publishes its reports until `stop()`.

    `session` is a Zenoh session (fleetplan.bus.session.open_session), `signer` a
    fleetplan.bus.auth.Signer for this vehicle, `clock.now()` seconds since the plan epoch."""

    def __init__(self, link: Link, name: str, *, session, fleet: str, signer, clock, origin: Origin | None,
                 vehicle: VehiclePlan | None = None, items: list[WireItem] | None = None,
                 nav_hz: float = 2.0, status_hz: float = 1.0, lost_after_s: float = LOST_AFTER_S,
                 rx_lock: threading.Lock | None = None, on_position=None,
                 sign_lock: threading.Lock | None = None, rejected=lambda: 0, loaded=lambda: True,
                 periods_on_clock: bool = False) -> None:
        self.link, self.name = link, keys.check_name("vehicle", name)
        self.session, self.fleet, self.signer, self.clock = session, fleet, signer, clock
        self.origin, self.vehicle, self.items = origin, vehicle, list(items or [])
        self.nav_period, self.status_period = 1.0 / nav_hz, 1.0 / status_hz
        self.lost_after_s = lost_after_s
        # nav and status rates by `clock` (a dry run's sim time) instead of the wall; loss stays
        # a matter of wall time (heartbeats that stop arriving)
        self.periods_on_clock = periods_on_clock
        self.rx_lock = rx_lock or threading.Lock()
        # sign and send under one lock: reports from several threads (telemetry, commands)
        # must leave in sequence-number order, or a receiver's replay check drops them
        self.sign_lock = sign_lock or threading.Lock()
        self.on_position = on_position          # called (view, t) on each position fix
        self.status_extra: dict = {}            # merged into every status report (e.g. schedule lag)
        self.rejected = rejected                # () -> bus messages refused so far (bad MAC, stale, ...)
        self.loaded = loaded                    # () -> a verified mission is aboard
        self.view = VehicleView()
        self._nav_pub = session.declare_publisher(keys.vehicle(fleet, name, "nav"))
        self._status_pub = session.declare_publisher(keys.vehicle(fleet, name, "status"))
        self._token = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._next_nav = self._next_status = self._next_status_wall = -math.inf
        self.published = {"nav": 0, "status": 0}
        self.errors: list[str] = []

    # one report
    def _put(self, pub, msg: dict, kind: str) -> None:
        messages.validate(msg)
        with self.sign_lock:
            pub.put(self.signer.sign(msg, self.clock.now()))
            self.published[kind] += 1

    def publish_status(self, extra: dict | None = None) -> None:
        self._put(self._status_pub, status_message(self.name, self.view, self.clock.now(), self.vehicle,
                                                   self.items, rejected=self.rejected(), loaded=self.loaded(),
                                                   extra={**self.status_extra, **(extra or {})}),
                  "status")

    def _alive(self, alive: bool) -> None:
        if alive and self._token is None:
            self._token = self.session.liveliness().declare_token(keys.alive(self.fleet, self.name))
        elif not alive and self._token is not None:
            self._token.undeclare()
            self._token = None

    def poll(self, timeout_s: float = 0.1) -> None:
        """Take what the link has for up to `timeout_s`, publish what is due, check liveness."""
        now = time.monotonic()
        with self.rx_lock:
            msg = self.link.recv(TELEMETRY_TYPES, timeout_s)
        now = time.monotonic()
        before = self.view
        if msg is not None and msg.get_type() == "TIMESYNC":
            if msg.tc1 == 0:
                # a request: answer with our time (ns), as ground stations do; the answer leaves
                # after everything read before it has been handled (a dry run's lockstep uses that)
                self.link.send("timesync", int(self.clock.now() * 1e9), int(msg.ts1))
            msg = None
        if msg is not None:
            self.view = fold(self.view, msg, now)
        hb_at = self.link.last_heartbeat_at
        if hb_at is not None and (self.view.last_heartbeat is None or hb_at > self.view.last_heartbeat):
            # heartbeats read by someone else on this link (an upload, a command) count too
            self.view = fold(self.view, self.link.last_heartbeat, hb_at)
        v = self.view
        if v.last_heartbeat is not None and not v.lost and now - v.last_heartbeat > self.lost_after_s:
            self.view = v = replace(v, lost=True)
            self._alive(False)
            self.publish_status({"reason": f"no heartbeat for {now - before.last_heartbeat:.1f} s"})
            self._next_status = (self.clock.now() if self.periods_on_clock else now) + self.status_period
            return
        if v.last_heartbeat is not None and not v.lost:
            self._alive(True)
        if v.lost:
            return
        if msg is not None and msg.get_type() == "GLOBAL_POSITION_INT" and self.on_position is not None:
            self.on_position(v, self.clock.now())
        tick = self.clock.now() if self.periods_on_clock else now
        if msg is not None and msg.get_type() == "GLOBAL_POSITION_INT" and tick >= self._next_nav:
            nav = nav_message(self.name, v, self.clock.now(), self.origin)
            if nav is not None:
                self._put(self._nav_pub, nav, "nav")
                self._next_nav = tick + self.nav_period
        changed = (state_of(v) != state_of(before) or v.seq != before.seq or v.texts != before.texts)
        if v.last_heartbeat is not None and (changed or tick >= self._next_status
                                             or (self.periods_on_clock and now >= self._next_status_wall)):
            self.publish_status()
            self._next_status = tick + self.status_period
            self._next_status_wall = now + self.status_period

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.poll(0.1)
            except LinkError as exc:      # the connection itself failed (a serial port unplugged)
                self.errors.append(str(exc))
                time.sleep(0.2)
                self.poll_liveness()
            except Exception as exc:      # a bad value or a closing session: counted, never fatal
                self.errors.append(f"{type(exc).__name__}: {exc}")
                del self.errors[:-50]
                time.sleep(0.1)

    def poll_liveness(self) -> None:
        v = self.view
        if v.last_heartbeat is not None and not v.lost and time.monotonic() - v.last_heartbeat > self.lost_after_s:
            self.view = replace(v, lost=True)
            self._alive(False)
            self.publish_status({"reason": "link failed"})

    def start(self) -> "TelemetryPublisher":
        self._thread = threading.Thread(target=self._run, name=f"mavlink-telemetry-{self.name}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._alive(False)
        for pub in (self._nav_pub, self._status_pub):
            try:
                pub.undeclare()
            except Exception:
                pass
