"""The simulator's side of `fleetplan sim --mavlink`: a vehicle of sim_stub's world speaking
MAVLink (fleetplan.mavlink.world_vehicle), met by our ground side over UDP on 127.0.0.1."""

import math
import time

import pytest

import fleetplan.mavlink  # noqa: F401
from fleetplan.geodesy import geodetic_to_ned
from fleetplan.mavlink.link import Link, mav
from fleetplan.mavlink.mission_items import plan_mission
from fleetplan.mavlink.upload import load_mission
from tests.fleet_fixtures import plan_small
from tests.mavlink_helpers import free_udp_port


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    from fleetplan.plan import read_plan
    return read_plan(plan_small(tmp_path_factory.mktemp("world_vehicle")))


@pytest.fixture
def world_vehicle(plan):
    from fleetplan.agent.agent import AgentConfig
    from fleetplan.agent.from_plan import make_agent
    from fleetplan.clock import SimClock
    from fleetplan.dryrun import sim_config_for, site_declination_deg
    from fleetplan.mavlink.world_vehicle import WorldMavlinkVehicle
    from sim_stub.world import World

    world = World.from_plan(plan, sim_config_for(plan), 0)
    clock = SimClock(world.t)
    drivers = world.drivers()
    base = AgentConfig.for_vehicle(world.vehicle_params)
    port = free_udp_port()
    wv = WorldMavlinkVehicle(plan, "auv2", f"udpin:127.0.0.1:{port}", clock=clock,
                             agent=lambda helm: make_agent(plan, "auv2", helm, drivers["auv2"], clock, base=base,
                                                           sound_speed_mps=world.c_assumed,
                                                           declination_deg=site_declination_deg(plan),
                                                           deploy_time_s=None)).start()
    link = Link.open(f"udpout:127.0.0.1:{port}")
    try:
        yield world, clock, wv, link
    finally:
        link.close()
        wv.close()


def _command(link, command, *params):
    t = link.target
    link.send("command_long", t.system, t.component, command, 0, *(list(params) + [0.0] * (7 - len(params))))
    ack = link.recv("COMMAND_ACK", 3.0)
    assert ack is not None and ack.command == command
    return ack.result


def test_it_heartbeats_as_an_ardusub_submarine_and_holds_the_mission_uploaded(world_vehicle, plan):
    _, _, wv, link = world_vehicle
    target = link.wait_vehicle(5.0)
    assert (target.mav_type, target.autopilot) == (mav.MAV_TYPE_SUBMARINE, mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    items = plan_mission(plan, plan.vehicle("auv2"))
    report = load_mission(link, items)
    assert report.verified and len(wv.server.items) == len(items)
    assert len(wv.guidance.targets) == len(items)


def test_it_flies_its_uploaded_waypoints_on_the_simulators_clock_once_armed_and_started(world_vehicle, plan):
    world, clock, wv, link = world_vehicle
    link.wait_vehicle(5.0)
    items = plan_mission(plan, plan.vehicle("auv2"))
    load_mission(link, items)
    assert _command(link, mav.MAV_CMD_MISSION_START, 0.0, 0.0) == mav.MAV_RESULT_DENIED   # not armed
    assert _command(link, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mav.MAV_RESULT_ACCEPTED
    assert _command(link, mav.MAV_CMD_MISSION_START, 0.0, 0.0) == mav.MAV_RESULT_ACCEPTED
    # the vehicle's thread marks the start just after its ACK has gone out (so that nothing it
    # sends once the world moves on can overtake the ACK): allow it that moment
    deadline = time.monotonic() + 2.0
    while not wv.start_acked and time.monotonic() < deadline:
        time.sleep(0.005)
    assert wv.start_acked and wv.guidance.flying
    t0 = world.t
    while world.t < t0 + 60.0:                   # one minute of sim time, as fast as it goes
        world.step(0.25)
        clock.advance_to(world.t)
        wv.step()
    world.flush()
    truth = world.stream("auv2", "truth")
    home_n, home_e, _ = geodetic_to_ned(items[0].lat, items[0].lon, plan.origin)
    moved = math.hypot(truth["north_m"][-1] - home_n, truth["east_m"][-1] - home_e)
    assert moved > 20.0                          # under way on its first leg (about 1 m/s)
    assert truth["depth_m"][-1] > 2.0            # diving toward the mission's depth
    fix = None
    for _ in range(2000):                        # its telemetry, stamped in sim time, catches up
        fix = link.recv("GLOBAL_POSITION_INT", 1.0)
        if fix is None or fix.time_boot_ms >= 59_000:
            break
    assert fix is not None and fix.time_boot_ms >= 59_000
    n, e, _ = geodetic_to_ned(fix.lat * 1e-7, fix.lon * 1e-7, plan.origin)
    # the autopilot's (filter's) estimate, within a few metres of the truth, at depth
    assert math.hypot(n - truth["north_m"][-1], e - truth["east_m"][-1]) < 5.0
    assert fix.relative_alt < -2000
