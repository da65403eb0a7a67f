"""What an agent needs to load a mission comes with it: the site's declination is derived once by
the dispatcher, the agent process loads no heavy numerical or plotting module, and a mission
that cannot be flown (a bad declination, a behaviour set that does not build) is still refused
before deployment."""

import json
import subprocess
import sys
import time

import pytest

from fleetplan.bus import keys
from fleetplan.bus.session import open_session
from fleetplan.geomag import declination_deg
from tests.fleet_fixtures import live_fleet, plan_small

KEY = bytes(range(32))


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    return plan_small(tmp_path_factory.mktemp("fleet_mission_load"))


@pytest.fixture()
def fleet(plan_dir):
    with live_fleet(plan_dir, KEY) as f:
        yield f


def _ask(ep, d, name, msg) -> dict:
    with open_session(mode="client", connect=[ep]) as s:
        time.sleep(0.2)
        payload = d.signer.sign(msg, t=d.now())
        replies = [r for r in s.get(keys.vehicle("alpha", name, "mission"), payload=payload, timeout=5.0)
                   if r.ok is not None]
    return json.loads(replies[0].ok.payload.to_bytes())


def test_agent_filter_uses_the_declination_the_mission_carries(fleet):
    _, plan, agents, d = fleet
    d.wait_alive(5.0)
    d.deliver(timeout_s=10.0)
    expected = declination_deg(plan.origin.lat, plan.origin.lon, plan.epoch)
    assert d.mission_message(plan.vehicles[0].name)["declination_deg"] == pytest.approx(expected, abs=1e-9)
    assert all(a.agent.filter.cfg.declination_deg == pytest.approx(expected, abs=1e-9) for a in agents)


def test_mission_with_an_unphysical_declination_is_refused(fleet):
    ep, plan, agents, d = fleet
    d.wait_alive(5.0)
    name = plan.vehicles[0].name
    ack = _ask(ep, d, name, dict(d.mission_message(name), declination_deg=400.0))
    assert ack["ok"] is False and "declination_deg" in ack["reason"]
    assert agents[0].state == "waiting"


def test_mission_whose_behaviours_do_not_build_is_refused_before_deployment(fleet):
    ep, plan, agents, d = fleet
    d.wait_alive(5.0)
    name = plan.vehicles[0].name
    bad = "Behavior = BHV_NoSuchThing\n{\n  name = x\n}\n"
    ack = _ask(ep, d, name, dict(d.mission_message(name), bhv=bad))
    assert ack["ok"] is False and "not implemented" in ack["reason"]
    assert agents[0].state == "waiting" and agents[0].agent is None


def test_agent_process_imports_no_heavy_module():
    code = ("import sys; from fleetplan.fleet.agent_node import preload; preload(); "
            "import fleetplan.commands.agent; "
            "print(sorted(m for m in ('scipy', 'matplotlib', 'casadi', 'pandas', 'ppigrf') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
