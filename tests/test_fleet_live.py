"""Agents and dispatcher on real Zenoh sessions: agents in client mode through a Python router.

Loopback only, explicit endpoints, multicast scouting off; a fresh port per test.
"""

import json
import time

import pytest

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Signer
from fleetplan.bus.session import open_session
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


def _wait(cond, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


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
        assert _wait(lambda: target.tally.rejected >= 3)
    assert ack["ok"] is False and "bad mac" in ack["reason"]
    assert all(a.state == "ready" for a in agents)          # nobody aborted
    assert any("not allowed" in r for r in target.tally.reasons)


def test_replayed_dispatcher_command_is_rejected(fleet):
    ep, plan, agents, d = fleet
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    item = d.command("DEPLOY")
    assert _wait(lambda: all(a.state == "deployed" for a in agents))
    with open_session(mode="client", connect=[ep]) as rogue:
        time.sleep(0.2)
        rogue.put(item["key"], item["payload"].encode())          # the same bytes again
        assert _wait(lambda: all(a.tally.rejected >= 1 for a in agents))
    assert all("replayed" in " ".join(a.tally.reasons) for a in agents)


def test_lost_agent_is_detected_by_liveliness_within_5_s(fleet):
    _, plan, agents, d = fleet
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    d.command("DEPLOY")
    d.deployed = True
    victim = agents[1]
    t0 = time.monotonic()
    victim.close()
    assert _wait(lambda: any(x["vehicle"] == victim.name for x in d.lost), 5.0)
    assert time.monotonic() - t0 < 5.0
    rec = next(x for x in d.lost if x["vehicle"] == victim.name)
    assert rec["uncovered_points"] > 0 and rec["extra_passes"]
