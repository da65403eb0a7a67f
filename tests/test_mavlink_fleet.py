"""Which vehicles are MAVLink in a dispatch, and keeping an autopilot on the plan's schedule."""

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.mavlink.fleet import parse_mapping, read_mapping_file
from fleetplan.mavlink.flight import fly_plan_vehicle
from fleetplan.mavlink.schedule import Schedule
from tests.plan_fixtures import synthetic_plan


def test_mapping_from_the_command_line_and_from_a_file(tmp_path):
    plan = synthetic_plan()
    f = tmp_path / "mavlink.toml"
    f.write_text('[mavlink]\nauv2 = "tcp:10.0.0.12:5760"\n')
    mapping = parse_mapping(["auv1=udpout:10.0.0.11:14550"], plan=plan) | read_mapping_file(f, plan=plan)
    assert mapping == {"auv1": "udpout:10.0.0.11:14550", "auv2": "tcp:10.0.0.12:5760"}


@pytest.mark.parametrize("entry, message", [("auv1", "NAME=CONNECTION"), ("auv7=udpin:0.0.0.0:1", "not in the plan"),
                                            ("a/b=udpin:0.0.0.0:1", "letters, digits")])
def test_a_bad_mapping_names_what_is_wrong(entry, message):
    with pytest.raises(UserError, match=message):
        parse_mapping([entry], plan=synthetic_plan())


def test_a_bad_mapping_file_names_the_key(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text("[mavlink]\nauv1 = 3\n")
    with pytest.raises(UserError, match="connection string") as info:
        read_mapping_file(f)
    assert "mavlink.auv1" in str(info.value)


def test_lag_is_the_path_the_vehicle_is_behind_the_plan():
    plan = synthetic_plan()
    v = plan.vehicle("auv1")
    sch = Schedule.of(v, gain_per_s=0.1, vmin=0.5, vmax=2.0)
    a, b = v.waypoints[0], v.waypoints[1]
    t = (a.t + b.t) / 2
    # at the planned point: on time; 10 m back along the leg: 10 m behind, so faster
    n, e, d = v.position_at(t)
    cmd0, lag0 = sch.speed_command(t, float(n), float(e), float(d), near=0)
    leg = np.array([b.north - a.north, b.east - a.east, b.depth - a.depth])
    back = np.array([n, e, d], float) - 10.0 * leg / np.linalg.norm(leg)
    cmd1, lag1 = sch.speed_command(t, *back, near=0)
    assert abs(lag0) < 0.01 and lag1 == pytest.approx(10.0, abs=0.01)
    assert cmd0 == pytest.approx(a.speed, abs=1e-6) and cmd1 == pytest.approx(min(a.speed + 1.0, 2.0))


def test_the_schedule_keeper_holds_an_autopilot_to_the_plans_times_on_the_measure_legs():
    plan = synthetic_plan()
    v = plan.vehicle("auv1")
    err = {}
    for keep in (False, True):
        tr = fly_plan_vehicle(plan, "auv1", keep_schedule=keep)
        pn, pe, _ = v.position_at(tr["t"])
        measuring = np.array([v.leg_at(t).leg == "measure" for t in tr["t"]])
        err[keep] = np.percentile(np.hypot(tr["north_m"] - pn, tr["east_m"] - pe)[measuring], 95)
    # where the ship's pass is timed, the keeper holds the vehicle inside the plan's 1 m
    # position tolerance; flown on waypoints and leg speeds alone it drifts by metres
    assert err[True] < 1.0 < err[False]
