"""Re-timing as behaviour updates: what changes in a vehicle's running mission when a pass moves."""

import re

import pytest

from fleetplan.agent.mission import legs_of
from fleetplan.fleet.retiming import apply_retime, retime_updates
from tests.fleet_fixtures import plan_small, small_mission


@pytest.fixture(scope="module")
def lone_plan(tmp_path_factory):
    """The fleet test mission flown by one vehicle (its loiters are BHV_Rendezvous)."""
    from fleetplan.commands.plan import plan_to_directory
    from fleetplan.plan import read_plan

    d = tmp_path_factory.mktemp("lone")
    track, survey = small_mission(d / "mission")
    survey.write_text(survey.read_text().replace("vehicles = 3", "vehicles = 1").replace("lanes = 3", "lanes = 1"))
    plan_to_directory(track, survey, d / "plan", optimise=False)
    return read_plan(d / "plan")


@pytest.fixture(scope="module")
def fleet_plan(tmp_path_factory):
    from fleetplan.plan import read_plan

    return read_plan(plan_small(tmp_path_factory.mktemp("retime_fleet")))


def _values(updates, param):
    out = {}
    for bhv, text in updates.items():
        for pair in text.split("#"):
            p, _, v = pair.partition("=")
            if p.strip() == param:
                out[bhv] = float(v)
    return out


def test_lane_gate_and_rendezvous_arrival_times_shift_by_the_delta(lone_plan):
    name = lone_plan.vehicles[0].name
    t_now = lone_plan.passes[0].t_gate + 30.0
    new = apply_retime(lone_plan, lone_plan, t_now=t_now, pass_index=1, delta_s=20.0)
    up = retime_updates(lone_plan, lone_plan, new, name, t_now)["updates"]
    legs = {f"leg{lg.index:03d}_lane_p{lg.pass_index}": lg for lg in legs_of(lone_plan.vehicle(name))
            if lg.kind == "lane"}
    gates = _values(up, "gate_time")
    assert set(gates) == {n for n, lg in legs.items() if lg.pass_index >= 1}
    for n, g in gates.items():
        assert abs(g - (lone_plan.passes[legs[n].pass_index].t_gate + 20.0)) < 0.01, n
    arrivals = _values(up, "arrival_time")
    assert arrivals and all(re.match(r"leg\d{3}_rendezvous$", n) for n in arrivals)
    text = {m.group(1): float(m.group(2)) for m in re.finditer(
        r"name = (leg\d{3}_rendezvous)\n(?:.*\n)*?\s*arrival_time = ([\d.]+)", _mission(lone_plan, name))}
    for n, t in arrivals.items():
        assert abs(t - (text[n] + 20.0)) < 0.01, n


def _mission(plan, name):
    from fleetplan.agent.mission import mission_bhv

    return mission_bhv(plan, name)


def test_legs_flown_before_the_re_timing_get_no_updates(fleet_plan):
    t_now = fleet_plan.passes[1].t_gate - 120.0
    new = apply_retime(fleet_plan, fleet_plan, t_now=t_now, pass_index=2, delta_s=30.0)
    for v in fleet_plan.vehicles:
        up = retime_updates(fleet_plan, fleet_plan, new, v.name, t_now)["updates"]
        ended = {lg.index for lg in legs_of(v) if lg.t_end <= t_now}
        touched = {int(n[3:6]) for n in up if n.startswith("leg")}
        assert ended and not (touched & ended), v.name
        assert up, v.name


def test_a_second_re_timing_updates_only_what_it_changes(fleet_plan):
    name = fleet_plan.vehicles[0].name
    t1 = fleet_plan.passes[1].t_gate - 150.0
    p1 = apply_retime(fleet_plan, fleet_plan, t_now=t1, pass_index=2, delta_s=10.0)
    p2 = apply_retime(p1, fleet_plan, t_now=t1 + 20.0, pass_index=2, delta_s=14.0)
    up = retime_updates(fleet_plan, p1, p2, name, t1 + 20.0)["updates"]
    gates = _values(up, "gate_time")
    assert gates and all(abs(g - (fleet_plan.passes[2].t_gate + 14.0)) < 0.01 for g in gates.values())
    assert not any("_lane_p1" in n or "_lane_p0" in n for n in up)
