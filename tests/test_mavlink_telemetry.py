"""A MAVLink vehicle's telemetry on a real Zenoh session: the fleet's nav and status reports,
signed, in the plan's local frame; commands from the bus; a silent vehicle reported lost."""

import contextlib
import math
import threading
import time

import numpy as np
import pytest

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Signer, Verifier
from fleetplan.bus.session import open_session
from fleetplan.clock import WallClock
from fleetplan.geodesy import geodetic_to_ned, ned_to_geodetic
from fleetplan.mavlink.bridge import FastClock, MavlinkBridge
from fleetplan.mavlink.mission_items import home_of
from fleetplan.mavlink.telemetry import VehicleView, fold, nav_mode_of, state_of
from fleetplan.mavlink.vehicle import P_SURFACE_HPA, RHO_G
from tests.conftest import wait_until
from tests.mavlink_helpers import free_tcp_port, sim_vehicle
from tests.plan_fixtures import synthetic_plan

KEY = bytes(range(32))
FLEET = "trial"
NAV_FIELDS = ("name", "t", "north", "east", "depth", "heading_deg", "speed", "mode")


@contextlib.contextmanager
def mavlink_fleet(time_scale=1.0, clock=None):
    """A simulated vehicle, its bridge on one Zenoh peer, a dispatcher's view on another."""
    plan = synthetic_plan()
    clock = clock or WallClock(time.time())
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    seen = {"nav": [], "status": [], "alive": []}
    # one Verifier per subscription: Zenoh may run two subscriptions' callbacks on different
    # threads, so one sender's nav and status can be checked out of their signing order
    verifiers = {"nav": Verifier(KEY, FLEET), "status": Verifier(KEY, FLEET)}
    lock = threading.Lock()

    def collect(kind):
        def cb(sample):
            with lock:
                seen[kind].append(verifiers[kind].verify(bytes(sample.payload.to_bytes()), clock.now()))
        return cb

    start = home_of(plan, plan.vehicle("auv1"))[:2]
    with sim_vehicle(start=start, time_scale=time_scale) as (dev, sub), \
            open_session(listen=[ep]) as dispatcher, open_session(connect=[ep]) as vehicle_side:
        subs = [dispatcher.declare_subscriber(keys.all_vehicles(FLEET, "nav"), collect("nav")),
                dispatcher.declare_subscriber(keys.all_vehicles(FLEET, "status"), collect("status")),
                dispatcher.liveliness().declare_subscriber(
                    keys.alive(FLEET), lambda s: seen["alive"].append(str(s.kind)), history=True)]
        bridge = MavlinkBridge("auv1", dev, plan, session=vehicle_side, fleet=FLEET,
                               signer=Signer(KEY, FLEET, "auv1"), clock=clock, heartbeat_timeout_s=5)
        bridge.connect()
        bridge.load()
        bridge.start()
        try:
            yield plan, sub, bridge, dispatcher, seen, clock
        finally:
            bridge.close()
            for s in subs:
                s.undeclare()


def test_nav_reports_carry_the_contract_fields_in_the_plans_local_frame():
    with mavlink_fleet() as (plan, sub, bridge, _d, seen, clock):
        assert wait_until(lambda: len(seen["nav"]) >= 3, 5)
        nav = seen["nav"][-1]
        lat, lon = ned_to_geodetic(sub.state.north, sub.state.east, sub.origin)
        n, e, _ = geodetic_to_ned(lat, lon, plan.origin)
    messages.validate(nav, expect="fleetplan.nav/1")
    assert all(k in nav for k in NAV_FIELDS) and nav["name"] == "auv1"
    # at rest at its launch point: GLOBAL_POSITION_INT's 1e-7 deg is about a centimetre
    w0 = plan.vehicle("auv1").waypoints[0]
    assert math.hypot(nav["north"] - float(n), nav["east"] - float(e)) < 0.05
    assert math.hypot(nav["north"] - w0.north, nav["east"] - w0.east) < 0.05
    assert nav["depth"] == pytest.approx(0.0, abs=0.01)
    assert nav["mode"] == "idle" and nav["autopilot_mode"] == "MANUAL"
    assert abs(nav["t"] - clock.now()) < 2.0


def test_deploy_on_the_bus_starts_the_mission_on_time_and_nav_follows_the_plan():
    scale = 12.0
    t_launch = synthetic_plan().vehicle("auv1").waypoints[0].t
    clock = FastClock(t_launch - 10.0, scale)      # DEPLOY 10 s (of plan time) before its launch
    with mavlink_fleet(time_scale=scale, clock=clock) as (plan, sub, bridge, dispatcher, seen, clock):
        signer = Signer(KEY, FLEET, "dispatch")

        def deployed():   # as a dispatcher does: re-send until the vehicle's status answers it
            if not any(s.get("command") == "DEPLOY" for s in seen["status"]):
                dispatcher.put(keys.vehicle(FLEET, "auv1", "cmd"),
                               signer.sign(messages.command("DEPLOY", "auv1"), clock.now()))
                time.sleep(0.2)
            return any(s["state"] == "deployed" for s in seen["status"])
        assert wait_until(deployed, 5)
        started = next(s["t"] for s in seen["status"] if s["state"] == "deployed")
        assert wait_until(lambda: sum(m["mode"] == "active" for m in seen["nav"]) >= 8, 8)
        navs = [m for m in seen["nav"] if m["mode"] == "active"]
        assert sub.state.seq >= 3           # it has reached waypoints and gone on
        lags = [s.get("schedule_lag_m") for s in seen["status"] if s["state"] == "deployed"]
        texts = {s["statustext"] for s in seen["status"]}
    # started at its planned launch (status 1 Hz of wall = 12 s of plan time), then brought
    # back to time: the start from rest and the link's latency (x12 here) put it behind at first
    assert t_launch <= started < t_launch + 1.5 * scale
    lags = [x for x in lags if x is not None]
    assert bridge.speed_commands > 0 and lags
    assert "Mission started" in texts              # the vehicle's STATUSTEXT, relayed
    assert abs(lags[-1]) < 5.0
    # every report lies near the planned path (straight legs between waypoints)
    v = plan.vehicle("auv1")
    pts = np.array([[w.north, w.east] for w in v.waypoints])
    def off_path(n, e):
        best = math.inf
        for a, b in zip(pts[:-1], pts[1:]):
            ab, ap = b - a, np.array([n, e]) - a
            u = np.clip(ap @ ab / max(ab @ ab, 1e-9), 0, 1)
            best = min(best, float(np.linalg.norm(ap - u * ab)))
        return best
    assert max(off_path(m["north"], m["east"]) for m in navs) < 3.0
    assert max(m["depth"] for m in navs) > 1.0        # it dived toward the survey depth
    legs = {s["leg"] for s in seen["status"] if s["state"] == "deployed"}
    assert legs <= {w.leg for w in v.waypoints} and legs


def test_a_vehicle_whose_heartbeat_stops_is_reported_lost_within_5_s():
    with mavlink_fleet() as (plan, sub, bridge, _d, seen, clock):
        assert wait_until(lambda: "SampleKind.PUT" in seen["alive"], 5)
        t0 = time.monotonic()
        sub.silent.set()
        assert wait_until(lambda: any(s["state"] == "lost" for s in seen["status"]), 5)
        lost_after = time.monotonic() - t0
        assert wait_until(lambda: "SampleKind.DELETE" in seen["alive"], 2)
        # and comes back when the heartbeat does
        n_put = seen["alive"].count("SampleKind.PUT")
        sub.silent.clear()
        assert wait_until(lambda: seen["alive"].count("SampleKind.PUT") > n_put, 5)
    assert lost_after < 5.0


class _Msg:
    def __init__(self, kind, **fields):
        self._kind = kind
        self.__dict__.update(fields)

    def get_type(self):
        return self._kind


def test_depth_comes_from_pressure_when_no_position_is_reported():
    depth_m = 12.5
    v = fold(VehicleView(), _Msg("SCALED_PRESSURE2", press_abs=P_SURFACE_HPA + depth_m * RHO_G / 100.0), 0.0)
    assert v.depth == pytest.approx(depth_m, abs=1e-6) and v.depth_source == "pressure"
    v = fold(v, _Msg("GLOBAL_POSITION_INT", lat=0, lon=0, relative_alt=-12000, hdg=9000, vx=100, vy=0), 0.0)
    v = fold(v, _Msg("SCALED_PRESSURE2", press_abs=P_SURFACE_HPA), 0.0)
    assert v.depth == pytest.approx(12.0) and v.heading_deg == 90.0 and v.speed == 1.0


def test_fleet_state_follows_the_autopilot_mode_and_mission_state():
    hb = dict(type=12, autopilot=3, custom_mode=3, base_mode=1 | 128, system_status=4)
    v = fold(VehicleView(), _Msg("HEARTBEAT", **hb), 0.0)
    assert v.mode == "AUTO" and v.armed and state_of(v) == "deployed" and nav_mode_of(v) == "active"
    v = fold(v, _Msg("MISSION_CURRENT", seq=5, total=9, mission_state=5), 0.0)   # COMPLETE
    assert state_of(v) == "done" and nav_mode_of(v) == "done"
