"""QGC WPL 110 export (ArduSub-style), checked by loading it with pymavlink's mavwp loader."""

from __future__ import annotations

import pytest
from pymavlink import mavutil, mavwp

from fleetplan.exports import wpl
from fleetplan.exports.legs import segments
from tests.plan_fixtures import synthetic_plan, synthetic_spec

M = mavutil.mavlink
DEG_TOL = 1e-7          # about 1 cm of latitude
ALT_TOL_M = 0.01


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    d = tmp_path_factory.mktemp("wpl")
    plan, spec = synthetic_plan(), synthetic_spec()
    wpl.write(plan, spec, d)
    out = {}
    for v in plan.vehicles:
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(d / f"{v.name}.waypoints"))
        out[v.name] = [loader.wp(i) for i in range(n)]
    return plan, spec, d, out


def test_file_starts_with_the_format_line_and_uses_tabs(loaded):
    _, _, d, _ = loaded
    lines = (d / "auv1.waypoints").read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    assert all(len(l.split("\t")) == 12 for l in lines[1:])


def test_home_is_sequence_zero_at_the_launch_point_on_the_surface(loaded):
    plan, spec, _, out = loaded
    for name, items in out.items():
        home = items[0]
        assert home.seq == 0 and home.current == 1 and home.command == M.MAV_CMD_NAV_WAYPOINT
        assert home.frame == M.MAV_FRAME_GLOBAL
        assert home.x == pytest.approx(spec.fleet.launch.lat, abs=DEG_TOL)
        assert home.y == pytest.approx(spec.fleet.launch.lon, abs=DEG_TOL)
        assert home.z == 0.0
        assert [w.seq for w in items] == list(range(len(items)))


def test_waypoints_match_the_plan_with_depth_as_negative_relative_altitude(loaded):
    plan, _, _, out = loaded
    for v in plan.vehicles:
        navs = [w for w in out[v.name][1:] if w.command == M.MAV_CMD_NAV_WAYPOINT]
        assert len(navs) == len(v.waypoints)
        for item, wp in zip(navs, v.waypoints):
            assert item.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT
            assert item.x == pytest.approx(wp.lat, abs=DEG_TOL)
            assert item.y == pytest.approx(wp.lon, abs=DEG_TOL)
            assert item.z == pytest.approx(-wp.depth, abs=ALT_TOL_M)
            assert item.autocontinue == 1
        assert min(w.z for w in navs) < -1.0, "fixture dives: depth must show as negative altitude"


def test_speed_in_force_on_each_leg_is_the_plan_speed_under_ardupilot_do_command_order(loaded):
    """ArduPilot starts the DO items that follow a NAV item once it advances past that NAV item,
    so the speed flown from waypoint k is the last DO_CHANGE_SPEED before waypoint k+1's item."""
    plan, _, _, out = loaded
    for v in plan.vehicles:
        speed, nav_seen, flown = None, -1, {}
        for item in out[v.name][1:]:
            if item.command == M.MAV_CMD_DO_CHANGE_SPEED:
                assert item.param3 == -1          # leave throttle alone
                speed = item.param2
            elif item.command == M.MAV_CMD_NAV_WAYPOINT:
                if nav_seen >= 0:
                    flown[nav_seen] = speed
                nav_seen += 1
        for s in segments(v):
            if s.moves:
                assert flown[s.index] == pytest.approx(s.speed_mps, abs=1e-6), s.index
        n_changes = sum(1 for w in out[v.name] if w.command == M.MAV_CMD_DO_CHANGE_SPEED)
        distinct_runs = 1 + sum(1 for a, b in zip(segments(v), segments(v)[1:])
                                if abs(a.speed_mps - b.speed_mps) > 1e-3)
        assert n_changes == distinct_runs       # a command only where the speed changes


def test_export_reads_back_after_pymavlink_saves_it(loaded, tmp_path):
    """MAVProxy's `wp save` path: pymavlink writes the loaded mission and reads the same back."""
    plan, _, d, out = loaded
    loader = mavwp.MAVWPLoader()
    loader.load(str(d / "auv2.waypoints"))
    loader.save(str(tmp_path / "again.waypoints"))
    again = mavwp.MAVWPLoader()
    again.load(str(tmp_path / "again.waypoints"))
    assert again.count() == len(out["auv2"])
    for i in range(again.count()):
        a, b = again.wp(i), out["auv2"][i]
        assert (a.command, a.frame) == (b.command, b.frame)
        assert a.x == pytest.approx(b.x, abs=1e-6) and a.z == pytest.approx(b.z, abs=ALT_TOL_M)
