"""The world as a dry run uses it: built from a plan, driven through VehicleDrivers, perturbed,
deterministic for a seed, written as a run directory the vehicle-log reader loads."""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
import pytest

from fleetplan.csvio import read_csv
from fleetplan.geodesy import Origin
from fleetplan.plan import Pass, Plan, VehiclePlan, Waypoint
from fleetplan.track import LocalTrack
from fleetplan.vehicle_io import Actuators
from fleetplan.vlog import read_vlog
from sim_stub.config import load_sim_config
from sim_stub.world import World

EPOCH = datetime(2026, 6, 1, 12, tzinfo=timezone.utc)
ORIGIN = Origin(36.6, -121.9)


def make_plan() -> Plan:
    t = np.array([0.0, 400.0])
    ship = LocalTrack(t=t, north=np.array([600.0, -600.0]), east=np.zeros(2), heading_deg=np.full(2, 180.0))

    def wp(t, n, e, d, leg="measure"):
        return Waypoint(t, n, e, d, 0.0, 0.0, 1.5, leg, 0, 0)

    vehicles = tuple(VehiclePlan(f"auv{k + 1}", (wp(0.0, -150.0, 3.0 * k, 0.0, "transit"),
                                               wp(100.0, 0.0, 3.0 * k, 10.0), wp(300.0, 300.0, 3.0 * k, 10.0)))
                     for k in range(2))
    return Plan(epoch=EPOCH, origin=ORIGIN, ship_track=ship, passes=(Pass(0, 180.0, 200.0, "reciprocal"),),
                vehicles=vehicles, grid=(),
                ship={"length_m": 60.0, "beam_m": 10.0, "draft_m": 3.0,
                      "transponders": [{"id": "S1", "x": 25.0, "y": 0.0, "z": 2.5},
                                       {"id": "S2", "x": -25.0, "y": 3.0, "z": 2.5}]})


def drive(w: World, seconds: float, act=Actuators(rpm=1500.0, elevator_rad=0.02)):
    readings = {n: [] for n in w.names}
    drivers = w.drivers()
    for d in drivers.values():
        d.command(act)
    while w.t < seconds - 1e-9:
        w.step(0.25)
        for n, d in drivers.items():
            readings[n] += d.read()
    return readings


def test_vehicles_start_at_their_first_waypoints_pointing_at_the_second():
    w = World.from_plan(make_plan(), seed=1)
    x = w.truth("auv2")
    assert (x["north_m"], x["east_m"], x["depth_m"]) == pytest.approx((-150.0, 3.0, 0.0))
    assert x["heading_deg"] == pytest.approx(0.0, abs=1e-9)


def test_drivers_deliver_new_readings_in_time_order_with_ship_reports_and_beacons():
    w = World.from_plan(make_plan(), seed=1)
    got = drive(w, 30.0)["auv1"]
    arrival = [r.row.get("t_received", r.row["t"]) for r in got]
    assert arrival == sorted(arrival)
    ship = [r for r in got if r.stream == "ship"]
    assert all(r.row["t_received"] > r.row["t"] for r in ship)      # over the acoustic link
    streams = {r.stream for r in got}
    assert {"compass", "depth", "attitude", "speed", "imu", "ship", "beacons"} <= streams
    assert "mag" not in streams                       # logged, not delivered by default
    assert len([r for r in got if r.stream == "compass"]) == 120   # 4 Hz, each once


def test_write_run_gives_ship_csv_and_vehicle_logs_the_reader_loads(tmp_path):
    w = World.from_plan(make_plan(), seed=1)
    drive(w, 60.0)
    w.write_run(tmp_path)
    ship = read_csv(tmp_path / "ship.csv", required=("t", "north_m", "east_m", "heading_deg"))
    assert len(ship["t"]) == 60
    for name in ("auv1", "auv2"):
        log = read_vlog(tmp_path / "vehicles" / name)
        assert log.epoch == EPOCH and log.origin == ORIGIN
        assert 1400.0 < log.sound_speed_mps < 1560.0
        assert log.has("truth") and log.has("mag") and log.has("ranges")
        n, e, d = log.beacon_positions("S1", [30.0])
        assert d[0] == pytest.approx(2.5)
        assert abs(n[0] - (600.0 - 3.0 * 30.0 + 25.0 * -1.0)) < 3.0   # bow transponder, heading south


def test_ship_late_at_a_pass_is_where_the_plan_had_it_d_seconds_earlier():
    cfg = load_sim_config(overrides={"ship": {"late_s": [{"pass": 0, "late_s": 60.0}]}})
    w = World.from_plan(make_plan(), cfg, seed=1)
    n, e, _ = w.ship.state(200.0)
    planned_n, _, _ = make_plan().ship_track.at(140.0)
    assert n[0] == pytest.approx(planned_n, abs=1e-6)
    assert w.ship.state(0.0)[0][0] == pytest.approx(600.0)


def test_same_seed_same_run_other_seed_other_noise():
    a, b, c = (World.from_plan(make_plan(), seed=s) for s in (5, 5, 6))
    for w in (a, b, c):
        drive(w, 20.0)
    ma, mb, mc = (w.stream("auv1", "mag")["bx_nT"] for w in (a, b, c))
    assert np.array_equal(ma, mb)
    assert not np.array_equal(ma, mc)


def test_a_lost_vehicle_goes_silent_ignores_commands_and_floats_up():
    w = World.from_plan(make_plan(), seed=1)
    drive(w, 40.0)
    w.lose("auv2", 40.0)
    later = drive(w, 200.0)
    assert later["auv2"] == [] and later["auv1"]
    tr = w.stream("auv2", "truth")
    assert tr["t"][-1] == pytest.approx(200.0)
    at_loss = np.interp(45.0, tr["t"], tr["depth_m"])
    assert tr["rpm"][-1] == 0.0
    assert tr["depth_m"][-1] < max(at_loss - 2.0, 0.01)   # positively buoyant: rising at ~2 cm/s


def test_a_world_without_a_plan_uses_the_bayview_site():
    w = World.single(config="missions/sim/bayview.toml", seed=1)
    assert (w.origin.lat, w.origin.lon) == (47.98, -116.56)
    assert 14.0 < w.declination_deg < 17.0          # IGRF-14 at Bayview, 2009
    drive(w, 10.0)
    assert set(np.unique(w.stream("auv1", "ranges")["beacon"])) <= {"B1", "B2", "B3", "B4"}


def test_late_at_a_pass_the_plan_does_not_have_is_a_user_error():
    from fleetplan.errors import UserError
    cfg = load_sim_config(overrides={"ship": {"late_s": [{"pass": 7, "late_s": 60.0}]}})
    with pytest.raises(UserError):
        World.from_plan(make_plan(), cfg, seed=1)


def test_ship_speed_error_and_wander_move_it_off_the_plan():
    cfg = load_sim_config(overrides={"ship": {"speed_error": 0.05, "wander_m": 4.0}})
    w = World.from_plan(make_plan(), cfg, seed=1)
    n, e, _ = w.ship.state(np.array([200.0]))
    assert abs(n[0] - (600.0 - 3.0 * 200.0 * 1.05)) < 0.5       # 5 % fast along the track
    lateral = np.abs(w.ship.state(np.linspace(0, 400, 200))[1])
    assert 1.0 < lateral.max() < 4.5


def test_ranges_to_the_ship_transponders_follow_the_moving_ship():
    cfg = load_sim_config(overrides={"ranging": {"outlier_probability": 0.0, "outlier_poor_geometry": 0.0}})
    w = World.from_plan(make_plan(), cfg, seed=1)
    drive(w, 120.0)
    rt = w.stream("auv1", "ranges_truth")
    r = w.stream("auv1", "ranges")
    assert set(np.unique(r["beacon"])) == {"S1", "S2"}
    tr = w.stream("auv1", "truth")
    sel = r["beacon"] == "S1"
    p = np.column_stack([np.interp(r["t"][sel], tr["t"], tr[c]) for c in ("north_m", "east_m", "depth_m")])
    s = w.ship.transponder_ned(r["t"][sel], 0)
    assert np.allclose(rt["true_range_m"][sel], np.linalg.norm(p - s, axis=1), rtol=0.01, atol=3.0)


def test_a_current_varying_in_space_still_steps():
    cfg = load_sim_config(overrides={"water": {"gradient_per_s": [[0.0, 0.001], [0.0, 0.0]]}})
    w = World.from_plan(make_plan(), cfg, seed=1)
    drive(w, 20.0)
    tr = w.stream("auv2", "truth")
    assert tr["current_n_mps"][-1] != tr["current_n_mps"][0]
