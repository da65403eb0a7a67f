"""BHV_LaneRun: hold a lane set off the ship's track and pass its gate at the planned time."""

import math

import pytest

from behaviors.helm import Helm
from behaviors.lanerun import LaneRun
from behaviors.objective import Domain
from tests.test_helm_vehicle import KinematicVehicle, fly

SHIP_V = 3.0          # ship steams north at 3 m/s from (0, -500) at t = 0


def ship_reports(h, t):
    if int(round(t * 10)) % 100 == 0:            # a ship report every 10 s
        h.post("SHIP_X", 0.0)
        h.post("SHIP_Y", -500.0 + SHIP_V * t)
        h.post("SHIP_HEADING", 0.0)
        h.post("SHIP_SPEED", SHIP_V)
        h.post("SHIP_TIME", t)


def run(gate_time):
    lane = LaneRun(name="lane", lane_offset=50, span="-100:60", gate_time=gate_time, speed=1.5,
                   speed_min=0.6, speed_max=2.5, depth=8, gateflag="GATE = $[OSX],$[OSY]",
                   endflag="LANE_DONE = true")
    helm = Helm([lane], domain=Domain(max_speed_mps=3.0, max_depth_m=50.0, optional=frozenset()))
    v = KinematicVehicle(x_m=35.0, y_m=60.0, heading_deg=0.0, speed_mps=1.0, depth_m=8.0)
    track = []
    decs = fly(helm, v, 900.0, each=lambda h, t: (ship_reports(h, t), track.append((t, v.x_m, v.y_m, v.depth_m))),
               until=lambda h, t: not h.behaviors)
    return helm, decs, track


@pytest.mark.parametrize("gate_time", [300.0, 450.0])
def test_speed_adjusts_so_the_gate_is_passed_at_the_planned_time(gate_time):
    # the gate: 50 m to starboard of where the ship will be at gate_time
    helm, decs, track = run(gate_time)
    gate_y = -500.0 + SHIP_V * gate_time
    t_gate = next(t for t, x, y, d in track if y >= gate_y)
    assert abs(t_gate - gate_time) < 3.0
    assert abs(helm.bb.get("LANE_GATE_ERROR")) < 3.0


def test_lane_is_held_straight_and_level_over_the_span():
    helm, decs, track = run(300.0)
    gate_y = -500.0 + SHIP_V * 300.0
    on_span = [(x, d) for t, x, y, d in track if gate_y - 60 <= y <= gate_y + 60]
    assert on_span
    assert max(abs(x - 50.0) for x, d in on_span) < 1.0
    assert max(abs(d - 8.0) for x, d in on_span) < 0.1
    assert helm.bb.get("LANE_DONE") == "true"


def test_speed_stays_within_its_limits():
    helm, decs, track = run(300.0)
    speeds = [d.speed_mps for d in decs if d.ok]
    assert min(speeds) >= 0.6 - 1e-9 and max(speeds) <= 2.5 + 1e-9
    # a gate 300 s away needs about 1.1 m/s, not the nominal 1.5
    assert any(abs(s - 1.5) > 0.2 for s in speeds)


def test_fixed_lane_from_start_and_end_points():
    lane = LaneRun(name="lane", start=(0, 0), end=(0, 200), gate=(0, 100), gate_time=100.0,
                   speed_min=0.5, speed_max=2.0)
    helm = Helm([lane], domain=Domain(max_speed_mps=3.0))
    v = KinematicVehicle(x_m=-10.0, y_m=-20.0, heading_deg=0.0, speed_mps=1.0)
    times = []
    fly(helm, v, 400.0, each=lambda h, t: times.append((t, v.y_m)), until=lambda h, t: not h.behaviors)
    t_gate = next(t for t, y in times if y >= 100.0)
    assert abs(t_gate - 100.0) < 3.0
    assert math.isclose(v.x_m, 0.0, abs_tol=1.0)
