"""The magnetic world: Earth + site offset + drift, a multi-dipole ship whose signature follows
its heading, and the compass deviation that steel causes."""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np

from fleetplan.geomag import earth_field_ned
from fleetplan.vehicle_io import Actuators
from sim_stub.config import load_ship_model, load_sim_config
from sim_stub.magnetics import EarthField, ShipMagnet
from sim_stub.ship import Ship, straight_track
from sim_stub.world import World

BAYVIEW = earth_field_ned(47.98, -116.56, datetime(2009, 10, 1, tzinfo=timezone.utc))


def keel_profile(heading_deg: float, depth_m: float = 10.0) -> np.ndarray:
    """Total-field anomaly along the keel line at beam's depth under a 60 m ship."""
    ship = ShipMagnet.from_model(load_ship_model("generic_60m"))
    h = np.radians(heading_deg)
    x = np.linspace(-80.0, 80.0, 321)
    pts = np.column_stack([x * np.cos(h), x * np.sin(h), np.full_like(x, depth_m)])
    earth = np.tile(BAYVIEW, (len(x), 1))
    b = ship.field_nt(pts, np.zeros((len(x), 2)), np.full(len(x), h), earth)
    return np.linalg.norm(earth + b, axis=1) - np.linalg.norm(earth, axis=1)


def test_ship_anomaly_at_beams_depth_is_a_few_thousand_nt():
    peak = np.abs(keel_profile(0.0)).max()
    assert 1500.0 < peak < 8000.0


def test_ship_signature_changes_with_heading():
    north, east = keel_profile(0.0), keel_profile(90.0)
    assert np.abs(north - east).max() > 100.0


def test_ship_field_falls_off_like_a_dipole_far_away():
    near, far = np.abs(keel_profile(0.0, 10.0)).max(), np.abs(keel_profile(0.0, 100.0)).max()
    assert far < near / 100.0


def test_earth_field_has_a_site_offset_and_drifts_slowly():
    e = EarthField(BAYVIEW, np.array([0.0, 0.0, -300.0]), 15.0, 21600.0, 2.0, 0.0)
    total = e.total_nt(np.array([0.0, 1800.0, 3600.0, 7200.0]))
    assert abs(total[0] - (np.linalg.norm(BAYVIEW + [0, 0, -300.0]))) < 1.0
    assert 1.0 < np.ptp(total) < 60.0                      # tens of nT over two hours
    assert np.abs(np.diff(total)).max() < 30.0


def test_compass_swings_when_the_ship_passes_overhead():
    ship = Ship(straight_track(300.0, 0.0, 180.0, 3.0, 0.0, 400.0))
    cfg = load_sim_config(overrides={"water": {"current_ne_mps": [0.0, 0.0], "tidal_amplitude_mps": 0.0}})
    # one lane (3 m) off the keel line: straight under the keel the anomaly runs along the keel
    w = World.single(config=cfg, seed=3, depth_m=10.0, east_m=3.0, heading_deg=90.0, speed_mps=0.0, ship=ship)
    w.drivers()["auv1"].command(Actuators(rpm=0.0))
    w.run_until(200.0)
    c = w.stream("auv1", "compass")
    tr = w.stream("auv1", "truth")
    dev = (c["heading_deg"] + w.declination_deg - np.interp(c["t"], tr["t"], tr["heading_deg"]) + 180) % 360 - 180
    under = np.abs(c["t"] - 100.0) < 10.0                 # the ship's reference point overhead at 100 s
    far = c["t"] < 30.0
    assert np.abs(dev[under] - np.median(dev[far])).max() > 3.0
    assert np.abs(dev[far] - np.median(dev[far])).max() < 2.0


def test_ned_to_body_is_the_transpose_of_the_body_to_ned_rotation():
    from sim_stub.magnetics import ned_to_body, rot_body_to_ned
    rng = np.random.default_rng(0)
    roll, pitch, yaw = rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.5, 0.5, 50), rng.uniform(-3, 3, 50)
    v = rng.normal(0, 1e4, (50, 3))
    R = rot_body_to_ned(roll, pitch, yaw)
    assert np.allclose(ned_to_body(roll, pitch, yaw, v), np.einsum("mji,mj->mi", R, v), atol=1e-6)
