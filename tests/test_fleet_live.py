"""Agents and dispatcher on real Zenoh sessions: agents in client mode through a Python router.

Loopback only, explicit endpoints, multicast scouting off; a fresh port per test.
"""

import json
import time

import pytest

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Signer
from fleetplan.bus.session import open_session
from tests.conftest import wait_until
from tests.fleet_fixtures import live_fleet, plan_small

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    return plan_small(tmp_path_factory.mktemp("fleet_live"))


@pytest.fixture()
def fleet(plan_dir):
    """A router, one client-mode agent per vehicle and a client-mode dispatcher."""
    with live_fleet(plan_dir, KEY) as f:
        yield f


def test_missions_are_delivered_through_the_router_and_acknowledged(fleet):
    _, plan, agents, d = fleet
    d.wait_alive(5.0)
    ms = d.deliver(timeout_s=10.0)
    assert set(ms) == {v.name for v in plan.vehicles}
    assert all(a.state == "ready" and a.plan_id == d.plan_id for a in agents)
    assert all(d.acked[n]["ok"] for n in ms)


def test_vehicle_and_fleet_status_answer_queries(fleet):
    ep, plan, agents, d = fleet
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    with open_session(mode="client", connect=[ep]) as console:
        name = plan.vehicles[0].name
        st = [json.loads(r.ok.payload.to_bytes())
              for r in console.get(keys.vehicle("alpha", name, "status"), timeout=5.0) if r.ok is not None]
        fl = [json.loads(r.ok.payload.to_bytes())
              for r in console.get(keys.dispatcher("alpha", "status"), timeout=5.0) if r.ok is not None]
    assert messages.validate(st[0], expect="fleetplan.status/1")["state"] == "ready"
    assert messages.validate(fl[0], expect="fleetplan.fleet/1")["vehicles"][name]["acked"] is True


def test_forged_mission_and_rogue_abort_are_rejected_and_counted(fleet):
    ep, plan, agents, d = fleet
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    target = agents[0]
    with open_session(mode="client", connect=[ep]) as rogue:
        forged = Signer(OTHER_KEY, "alpha", "dispatcher").sign(d.mission_message(target.name), t=d.now())
        replies = list(rogue.get(keys.vehicle("alpha", target.name, "mission"), payload=forged, timeout=5.0))
        ack = json.loads(replies[0].ok.payload.to_bytes())
        time.sleep(0.2)
        rogue.put(keys.fleet_cmd("alpha"), json.dumps(messages.command("ABORT")).encode())
        rogue.put(keys.vehicle("alpha", target.name, "cmd"),
                  Signer(KEY, "alpha", "auv9").sign(messages.command("ABORT"), t=d.now()))
        assert wait_until(lambda: target.tally.rejected >= 3)
    assert ack["ok"] is False and "bad mac" in ack["reason"]
    assert all(a.state == "ready" for a in agents)          # nobody aborted
    assert any("not allowed" in r for r in target.tally.reasons)


def test_replayed_dispatcher_command_is_rejected(fleet):
    ep, plan, agents, d = fleet
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    item = d.command("DEPLOY")
    assert wait_until(lambda: all(a.state == "deployed" for a in agents))
    with open_session(mode="client", connect=[ep]) as rogue:
        time.sleep(0.2)
        rogue.put(item["key"], item["payload"].encode())          # the same bytes again
        assert wait_until(lambda: all(a.tally.rejected >= 1 for a in agents))
    assert all("replayed" in " ".join(a.tally.reasons) for a in agents)


def _deploy(d):
    """The dispatcher's synchronised start: every agent alive, every mission acknowledged, DEPLOY."""
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    d.command("DEPLOY")
    d.deployed = True


def test_lost_agent_is_detected_by_liveliness_within_5_s(fleet):
    _, plan, agents, d = fleet
    _deploy(d)
    victim = agents[1]
    t0 = time.monotonic()
    victim.close()
    assert wait_until(lambda: any(x["vehicle"] == victim.name for x in d.lost), 5.0)
    assert time.monotonic() - t0 < 5.0
    rec = next(x for x in d.lost if x["vehicle"] == victim.name)
    assert rec["uncovered_points"] > 0 and rec["extra_passes"]


def _behaviours(agent_node):
    ag = agent_node.agent
    return list(ag.helm.behaviors) + [b for bs in ag.staging.waiting.values() for b in bs]


def _deployed(fleet):
    _, plan, agents, d = fleet
    _deploy(d)
    assert wait_until(lambda: all(a.state == "deployed" for a in agents))
    assert all(a.fetch_plan() for a in agents)
    return plan, agents, d


def test_retimed_vehicle_keeps_its_helm_and_its_lane_gate_times_shift_by_the_delta(fleet):
    from fleetplan.fleet.retiming import retime_updates

    plan, agents, d = _deployed(fleet)
    a = agents[0]
    helm = a.agent.helm
    flown = helm.behaviors[0]
    flown.completed = True                      # a leg flown before the re-timing
    helm.post("LEG", 2.0)
    lanes = {b.name: b for b in _behaviours(a) if b.kind == "BHV_LaneRun"}
    gates = {n: b.gate_time for n, b in lanes.items()}
    deadlines = dict(a.agent.staging.deadlines)
    rec = d.retime(2, 30.0)
    assert wait_until(lambda: a.retimed)
    assert a.agent.helm is helm and flown.completed and helm.bb.num("LEG") == 2.0
    for n, b in lanes.items():
        shift = 30.0 if n.endswith("_p2") or n.endswith("_p3") else 0.0
        assert abs(b.gate_time - (gates[n] + shift)) < 0.01, n
    # the loiter before pass 2 hands over to its run-in 30 s later
    moved = [k for k in deadlines if abs(a.agent.staging.deadlines[k] - deadlines[k] - 30.0) < 0.5]
    assert moved
    # what a submerged vehicle derives aboard from the 24-byte frame is what the radio carried
    sent = [json.loads(x["payload"]) for x in d.outbox if x["key"].endswith(f"/{a.name}/cmd")][-1]
    assert sent["retime"]["pass"] == 2 and rec["delta_s"] == 30.0
    assert retime_updates(a.mission_plan, a.plan0, a.plan, a.name, sent["retime"]["t_now"])["updates"] == sent["updates"]
    assert bytes.fromhex(sent["acoustic"]).__len__() <= 32


def _decide(agent_node, t, depth_m):
    """One helm iteration of the vehicle at its first waypoint, `depth_m` down."""
    helm = agent_node.agent.helm
    w = agent_node.mission_plan.vehicle(agent_node.name).waypoints[3]
    helm.bb.set_nav(w.east, w.north, 90.0, 1.2, depth_m)
    d = helm.step(t)
    agent_node.agent.staging.sync()
    return d


def test_fleet_hold_keeps_each_vehicle_at_its_depth_on_station_until_resume(fleet):
    plan, agents, d = _deployed(fleet)
    t = plan.passes[0].t_gate - 60.0
    for a in agents:
        a.agent.helm.post("DEPLOY", "true")           # as the agent posts it at its deploy time
        a.agent.helm.post("LEG", 2.0)
        before = _decide(a, t, 7.3)
        assert before.ok and before.depth_m is not None
    d.command("HOLD")
    assert wait_until(lambda: all(a.state == "hold" for a in agents))
    for a in agents:
        held = _decide(a, t + 1.0, 7.3)
        # at the depth the hold found it (not the surface), under way round its station
        assert held.ok and abs(held.depth_m - 7.3) < 0.5 and held.speed_mps > 0.3, a.name
        assert held.states.get("fleet_hold") in ("running", "active")
        assert all(s == "idle" for n, s in held.states.items() if n.startswith("leg"))
    d.command("RESUME")
    assert wait_until(lambda: all(a.state == "deployed" for a in agents))
    for a in agents:
        resumed = _decide(a, t + 2.0, 7.3)
        assert resumed.ok and resumed.states.get("fleet_hold") == "idle"
        assert a.agent.helm.bb.num("LEG") == 2.0 and any(
            s in ("running", "active") for n, s in resumed.states.items() if n.startswith("leg002"))
