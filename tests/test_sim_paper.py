"""sim_stub against the seed paper (Armstrong et al. 2009, sec. V): an AUV flown by minimal
eq. 1 / eq. 2 controllers through a straight run, a circle and a pass under a ship; its logs
load with the vehicle-log reader; the magnetometer and compass behave as the paper measured."""

from __future__ import annotations

import numpy as np
import pytest

from fleetplan.vehicle_io import Actuators
from fleetplan.vlog import read_vlog
from sim_stub.config import load_sim_config
from sim_stub.magnetics import paper_lowpass
from sim_stub.ship import Ship, straight_track
from sim_stub.world import World

CALM = {"water": {"current_ne_mps": [0.0, 0.0], "tidal_amplitude_mps": 0.0}}


class PaperController:
    """Eq. 1 (PI on depth + P on pitch -> elevator) and eq. 2 (P on heading -> rudder), fed
    only by the vehicle's own sensor readings (compass is magnetic: add the declination)."""

    def __init__(self, declination_deg: float, pz=0.5, iz=0.05, ptheta=1.0, ppsi=1.0) -> None:
        self.decl = np.radians(declination_deg)
        self.pz, self.iz, self.ptheta, self.ppsi = pz, iz, ptheta, ppsi
        self.z = self.theta = self.psi = 0.0
        self.integral = 0.0

    def update(self, readings) -> None:
        for r in readings:
            if r.stream == "depth":
                self.z = r.row["depth_m"]
            elif r.stream == "attitude":
                self.theta = np.radians(r.row["pitch_deg"])
            elif r.stream == "compass":
                self.psi = np.radians(r.row["heading_deg"]) + self.decl

    def command(self, z_ref, psi_ref_deg, rpm, dt, rudder=None) -> Actuators:
        e = z_ref - self.z
        self.integral += e * dt
        # eq. 1; elevator > 0 pitches the nose down, theta_ref = 0 (pitch error taken as 0 - theta, sign
        # so that a nose-up vehicle is pushed nose down)
        elevator = self.pz * e + self.iz * self.integral + self.ptheta * (self.theta - 0.0)
        dpsi = (np.radians(psi_ref_deg) - self.psi + np.pi) % (2 * np.pi) - np.pi
        return Actuators(rpm=rpm, rudder_rad=self.ppsi * dpsi if rudder is None else rudder,
                         elevator_rad=elevator)


def fly(world: World, schedule, duration_s: float, dt: float = 0.25):
    """schedule(t) -> (depth_ref, heading_ref_deg, rpm, rudder or None)."""
    drv = world.drivers()[world.names[0]]
    ctl = PaperController(world.declination_deg)
    t_end = world.t + duration_s
    while world.t < t_end - 1e-9:
        ctl.update(drv.read())
        z, psi, rpm, rudder = schedule(world.t)
        drv.command(ctl.command(z, psi, rpm, dt, rudder))
        world.step(dt)
    return world


def total_field(world: World, name="auv1"):
    m = world.stream(name, "mag")
    b = np.column_stack([m["bx_nT"], m["by_nT"], m["bz_nT"]])
    return m["t"], paper_lowpass(np.linalg.norm(b, axis=1), 50.0)


@pytest.fixture(scope="module")
def straight_and_circle():
    """The paper's Fig. 5-8 run: 1 m deep, ~130 deg for 40 s, then counter-clockwise circles."""
    w = World.single(config=load_sim_config(overrides=CALM), seed=11, heading_deg=130.0, speed_mps=1.5)
    return fly(w, lambda t: (1.0, 130.0, 1500.0, None if t < 40.0 else -0.35), 130.0)


def test_depth_and_heading_controllers_hold_the_straight_run(straight_and_circle):
    tr = straight_and_circle.stream("auv1", "truth")
    s = (tr["t"] > 15) & (tr["t"] < 40)
    assert np.abs(tr["depth_m"][s] - 1.0).max() < 0.3
    assert np.abs(tr["heading_deg"][s] - 130.0).max() < 5.0
    assert abs(np.median(tr["speed_mps"][s]) - 1.5) < 0.1


def test_total_field_std_on_a_straight_level_run_is_about_21_nt(straight_and_circle):
    t, b = total_field(straight_and_circle)
    s = (t > 10) & (t < 40)                                  # the paper's 10-40 s window
    std = float(b[s].std())
    assert 12.0 < std < 32.0, std                            # paper: 21 nT


def test_uncalibrated_total_field_swings_several_hundred_nt_over_a_circle_lowest_near_north(straight_and_circle):
    w = straight_and_circle
    t, b = total_field(w)
    ref = b[(t > 10) & (t < 40)].mean()
    c = t > 50
    dev = b[c] - ref
    assert -1000.0 < dev.min() < -250.0, dev.min()           # paper: -475 nT and -425 nT
    tr = w.stream("auv1", "truth")
    h_at_min = np.interp(t[c][np.argmin(dev)], tr["t"], np.unwrap(np.radians(tr["heading_deg"])))
    off_north = abs((np.degrees(h_at_min) + 180.0) % 360.0 - 180.0)
    assert off_north < 60.0, off_north                       # paper: both minima near 0 deg


def test_circle_radius_and_roll_into_the_turn(straight_and_circle):
    tr = straight_and_circle.stream("auv1", "truth")
    c = tr["t"] > 60
    radius = 0.25 * (np.ptp(tr["north_m"][c]) + np.ptp(tr["east_m"][c]))
    assert 3.0 < radius < 7.0, radius
    assert np.median(tr["roll_deg"][c]) < -3.0               # port turn, heels to port


def test_passing_a_steel_piling_at_1_5_m_deflects_8000_nt_and_swings_the_compass_10_deg():
    cfg = load_sim_config(overrides={**CALM, "pilings": [{"north_m": 1.5, "east_m": 60.0}]})
    w = World.single(config=cfg, seed=5, heading_deg=90.0, speed_mps=1.5, depth_m=1.0)
    drv = w.drivers()["auv1"]
    ctl = PaperController(w.declination_deg)
    # steered on true heading and track so the geometry is the paper's; the compass is what we test
    while w.t < 80.0:
        ctl.update(drv.read())
        x = w.truth("auv1")
        rudder = 1.0 * np.radians(((90.0 - x["heading_deg"]) + 180) % 360 - 180) + 0.3 * x["north_m"]
        drv.command(ctl.command(1.0, 90.0, 1500.0, 0.25, rudder=rudder))
        w.step(0.25)
    tr = w.stream("auv1", "truth")
    cpa = np.hypot(tr["north_m"] - 1.5, tr["east_m"] - 60.0).min()
    assert abs(cpa - 1.5) < 0.3
    t, b = total_field(w)
    base = np.median(b[t < 20])
    deflection = np.abs(b - base).max()
    assert 5000.0 < deflection < 12000.0, deflection          # paper: ~8000 nT
    comp = w.stream("auv1", "compass")
    true_h = np.interp(comp["t"], tr["t"], np.unwrap(np.radians(tr["heading_deg"])))
    dev = (comp["heading_deg"] + w.declination_deg - np.degrees(true_h) + 180.0) % 360.0 - 180.0
    swing = 0.5 * np.ptp(dev[(comp["t"] > 25) & (comp["t"] < 55)])
    assert 6.0 < swing < 18.0, swing                          # paper: ~+-10 deg
    assert np.abs(dev[comp["t"] < 20] - np.median(dev[comp["t"] < 20])).max() < 2.5   # far away: +-0.5 deg class


def test_pass_under_the_ship_logs_load_with_the_vehicle_log_reader(tmp_path):
    """Straight run, circle and a pass under a 60 m ship at beam's depth, then write and read the logs."""
    ship = Ship(straight_track(400.0, 0.0, 180.0, 3.0, 0.0, 1000.0),
                ({"id": "T1", "x": 20.0, "y": 0.0, "z": 2.0}, {"id": "T2", "x": -20.0, "y": 0.0, "z": 2.0}))
    w = World.single(config=load_sim_config(overrides=CALM), seed=2, heading_deg=0.0, speed_mps=1.5,
                     depth_m=10.0, north_m=-40.0, ship=ship)
    # 0-40 s straight north at 10 m, 40-70 s a circle, then north again under the southbound ship
    fly(w, lambda t: (10.0, 0.0, 1500.0, None if (t < 40 or t > 70) else 0.35), 160.0)
    w.write_run(tmp_path)
    log = read_vlog(tmp_path / "vehicles" / "auv1")
    for stream in ("compass", "attitude", "depth", "speed", "imu", "mag", "ranges", "beacons", "truth"):
        assert log.has(stream), stream
    assert log.sound_speed_mps is not None and log.declination_deg is not None
    dur = log.streams["truth"]["t"][-1] - log.streams["truth"]["t"][0]
    assert abs(len(log.streams["compass"]["t"]) / dur - 4.0) < 0.1      # the paper's 4 Hz
    assert abs(len(log.streams["mag"]["t"]) / dur - 50.0) < 1.0
    # ship transponders ride on the reported ship track: many rows per beacon
    b = log.streams["beacons"]
    assert (b["beacon"] == "T1").sum() > 100
    # under the ship the total field rises by thousands of nT above the ambient
    t, tot = total_field(w)
    ambient = np.median(tot[t < 30])
    assert np.abs(tot - ambient).max() > 1500.0
    assert (tmp_path / "ship.csv").exists()
