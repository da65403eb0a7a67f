"""The dispatcher's view of a MAVLink vehicle: the same mission request and ack as a native agent."""

import functools
import time

from fleetplan.bus import keys
from fleetplan.bus.auth import Signer, Verifier
from fleetplan.bus.session import open_session
from fleetplan.clock import WallClock
from fleetplan.mavlink.bridge import MavlinkBridge
from fleetplan.mavlink.mission_items import differences
from fleetplan.mavlink.vehicle import MissionServer
from tests.mavlink_helpers import free_tcp_port, sim_vehicle
from tests.plan_fixtures import synthetic_plan

KEY = bytes(range(32, 64))
FLEET = "mixed"


def _mission_request(server_factory=MissionServer):
    plan = synthetic_plan()
    clock = WallClock(time.time())
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    dispatch = Signer(KEY, FLEET, "dispatch")
    with sim_vehicle(server_factory=server_factory) as (dev, sub), \
            open_session(listen=[ep]) as a, open_session(connect=[ep]) as b:
        bridge = MavlinkBridge("auv2", dev, plan, session=b, fleet=FLEET, signer=Signer(KEY, FLEET, "auv2"),
                               clock=clock, verifier=Verifier(KEY, FLEET), command_senders={"dispatch"},
                               heartbeat_timeout_s=5)
        bridge.start()
        try:
            time.sleep(0.3)
            request = {"schema": "fleetplan.mission/1", "vehicle": "auv2", "plan_id": "p-42",
                       "bhv": "// ignored by a MAVLink vehicle", "epoch": "2026-12-14T18:00:00Z",
                       "origin": {"lat": plan.origin.lat, "lon": plan.origin.lon}}
            replies = list(a.get(keys.vehicle(FLEET, "auv2", "mission"),
                                 payload=dispatch.sign(request, clock.now()), timeout=10.0))
            acks = [Verifier(KEY, FLEET).verify(bytes(r.ok.payload.to_bytes()), clock.now()) for r in replies]
            held = list(sub.server.items)
        finally:
            bridge.close()
    return bridge, acks, held


def test_a_mission_request_on_the_bus_uploads_verifies_and_acks():
    bridge, acks, held = _mission_request()
    assert len(acks) == 1 and acks[0]["ok"] and acks[0]["plan_id"] == "p-42"
    assert acks[0]["schema"] == "fleetplan.ack/1" and acks[0]["vehicle"] == "auv2"
    assert differences(bridge.items, held, ignore_home=False) == []


def test_a_refused_mission_acks_false_with_the_vehicles_reason():
    bridge, acks, held = _mission_request(functools.partial(MissionServer, capacity=3))
    assert len(acks) == 1 and not acks[0]["ok"]
    assert "MAV_MISSION_NO_SPACE" in acks[0]["reason"] and held == []
