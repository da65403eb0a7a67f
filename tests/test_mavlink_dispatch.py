"""MAVLink vehicles under the fleet's own dispatcher (fleetplan.fleet.dispatcher), unchanged:
missions delivered and acknowledged, a synchronised DEPLOY, the fleet followed, a re-timing."""

import contextlib
import dataclasses

import pytest

from fleetplan.bus.auth import Signer, Verifier
from fleetplan.bus.session import open_session
from fleetplan.mavlink.bridge import FastClock, MavlinkBridge
from tests.conftest import wait_until
from tests.mavlink_helpers import free_tcp_port, sim_vehicle
from tests.plan_fixtures import synthetic_plan

dispatcher_mod = pytest.importorskip("fleetplan.fleet.dispatcher")

KEY = bytes(range(64, 96))
FLEET = "mixed"
SCALE = 10.0


@contextlib.contextmanager
def mavlink_fleet_under_dispatch():
    plan = synthetic_plan()
    t0 = min(v.waypoints[0].t for v in plan.vehicles) - 20.0
    clock = FastClock(t0, SCALE)
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with contextlib.ExitStack() as stack:
        # the fleet's router (a Python session in router mode routes, as zenohd would); everyone
        # else a client of it, as `fleetplan dispatch` and `fleetplan agent` are by default
        stack.enter_context(open_session(mode="router", listen=[ep]))
        d = dispatcher_mod.Dispatcher(plan, FLEET, KEY, connect=[ep], clock=clock, terminal=False)
        stack.callback(d.close)
        bridges = {}
        for v in plan.vehicles:
            dev, sub = stack.enter_context(sim_vehicle(time_scale=SCALE))
            s = stack.enter_context(open_session(mode="client", connect=[ep]))
            # no plan given: the bridge flies what the dispatcher's mission carries
            b = MavlinkBridge(v.name, dev, None, session=s, fleet=FLEET, signer=Signer(KEY, FLEET, v.name),
                              clock=clock, verifier=Verifier(KEY, FLEET), command_senders={"dispatcher"},
                              heartbeat_timeout_s=5)
            b.start()
            stack.callback(b.close)
            bridges[v.name] = (b, sub)
        yield plan, d, bridges, clock


def test_the_dispatcher_delivers_deploys_and_follows_mavlink_vehicles():
    with mavlink_fleet_under_dispatch() as (plan, d, bridges, clock):
        d.wait_alive(10)
        ms = d.deliver(timeout_s=20)
        assert set(ms) == {v.name for v in plan.vehicles}
        for name, (b, sub) in bridges.items():
            assert d.acked[name]["ok"] and b.loaded.verified
            assert len(sub.server.items) == len(b.items) > 2
            assert b.plan0 is not None and len(b.plan0.vehicles) == len(plan.vehicles)   # the whole plan
        d.tick(clock.now(), [])                      # the dispatcher's second: DEPLOY, all together
        assert d.deployed

        def all_active():
            d.tick(clock.now(), [])
            st = d.fleet_status()["vehicles"]
            return all(st[n]["state"] == "deployed" and st[n]["alive"] for n in st)
        assert wait_until(all_active, 10)
        status = d.fleet_status()["vehicles"]
        assert all(status[n]["north"] is not None and status[n]["leg"] for n in status)
        assert not d.lost


def test_a_retiming_from_the_dispatcher_reaches_mavlink_vehicles_as_it_reaches_native_ones():
    from fleetplan.fleet.retiming import apply_retime, retime_of_command

    with mavlink_fleet_under_dispatch() as (plan, d, bridges, clock):
        d.wait_alive(10)
        d.deliver(timeout_s=20)
        d.tick(clock.now(), [])
        assert wait_until(lambda: all(b._deployed for b, _ in bridges.values()), 5)
        sent = d.command("RETIME", pass_index=0, delta_s=6.0)
        assert wait_until(lambda: all(b.retimed for b, _ in bridges.values()), 10)
        t_now = retime_of_command(sent["payload"])["t"]     # wherever the command carries it
        expected = apply_retime(plan, plan, t_now=t_now, pass_index=0, delta_s=6.0)
        for name, (b, sub) in bridges.items():
            # the same re-timed plan as the dispatcher's and a native agent's
            assert [w.t for w in b.vehicle.waypoints] == [w.t for w in expected.vehicle(name).waypoints]
            # and the vehicle holds the mission of the re-timed plan, resumed at an item still ahead
            assert [(i.x, i.y, i.z) for i in sub.server.items] == [(i.x, i.y, i.z) for i in b.items]
            wp = next(i.waypoint for i in b.items[sub.state.seq:] if i.waypoint is not None)
            assert b.vehicle.waypoints[wp].t > t_now


def test_fleetplan_mavlink_bridge_answers_the_dispatcher_as_an_agent_process(tmp_path):
    import subprocess
    import sys

    from fleetplan.bus.auth import generate_key_file
    from fleetplan.clock import WallClock
    from tests.mavlink_helpers import free_udp_port

    full = synthetic_plan()
    plan = dataclasses.replace(full, vehicles=full.vehicles[:1])      # a fleet of auv1, over MAVLink
    key = generate_key_file(tmp_path / "fleet.key")
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    port = free_udp_port()
    cli = [sys.executable, "-m", "fleetplan", "mavlink"]
    with open_session(mode="router", listen=[ep]):
        procs = [subprocess.Popen(cli + ["vehicle", "--listen", f"udpin:127.0.0.1:{port}", "--duration", "25"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True),
                 subprocess.Popen(cli + ["bridge", "--vehicle", "auv1", "--device", f"udpout:127.0.0.1:{port}",
                                         "--fleet", FLEET, "--connect", ep, "--key", str(tmp_path / "fleet.key"),
                                         "--duration", "25"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)]
        one = dispatcher_mod.Dispatcher(plan, FLEET, key, connect=[ep], terminal=False,
                                        clock=WallClock(plan.epoch.timestamp()))
        try:
            one.wait_alive(15)
            one.deliver(timeout_s=15)
        finally:
            one.close()
            for p in procs:
                p.terminate()
            logs = [p.communicate(timeout=10)[1] for p in procs]
    assert one.acked["auv1"]["ok"] and one.acked["auv1"]["source"] == "mavlink"
    assert "mission" in logs[1] and "loaded and verified" in logs[1]
