"""End to end on sim_stub's logs: a vehicle driven round the Bayview range, then post-processed.

The simulator is written independently of the post-processing; its logs are read back from
disk exactly as a real mission's would be.
"""

import math

import numpy as np
import pytest

from fleetplan import lowpass, magcal
from fleetplan.nav.post import smooth
from fleetplan.vehicle_io import Actuators
from fleetplan.vlog import read_vlog
from tests.conftest import ROOT

World = pytest.importorskip("sim_stub.world").World


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    w = World.single(config=str(ROOT / "missions" / "sim" / "bayview.toml"), seed=3, north_m=0.0, east_m=0.0,
                     depth_m=0.5, heading_deg=135.0, speed_mps=1.0)
    drv = w.drivers()["auv1"]
    state = {"depth": 0.5, "pitch": 0.0, "heading": 135.0}
    # straight, a full circle (the calibration manoeuvre), then the paper's course legs
    legs = [(60, "hold", 135.0), (110, "turn", 0.15), (170, "hold", 135.0), (230, "hold", 225.0), (330, "hold", 315.0)]
    while w.t < legs[-1][0]:
        for r in drv.read():
            if r.stream == "depth":
                state["depth"] = r.row["depth_m"]
            elif r.stream == "attitude":
                state["pitch"] = math.radians(r.row["pitch_deg"])
            elif r.stream == "compass":
                state["heading"] = r.row["heading_deg"] + w.declination_deg
        _, mode, value = next(leg for leg in legs if w.t < leg[0])
        if mode == "turn":
            rudder = value
        else:
            rudder = max(-0.35, min(0.35, 0.02 * ((value - state["heading"] + 180) % 360 - 180)))
        elevator = max(-0.35, min(0.35, 0.4 * (3.0 - state["depth"]) + 0.8 * state["pitch"]))
        drv.command(Actuators(rpm=1500, rudder_rad=rudder, elevator_rad=elevator))
        w.step(0.25)
    out = tmp_path_factory.mktemp("simrun")
    w.write_run(out)
    return read_vlog(out / "vehicles" / "auv1")


@pytest.fixture(scope="module")
def smoothed(sim_log):
    return smooth(sim_log)


def test_post_nav_on_simulated_logs_is_within_thirty_centimetres(sim_log, smoothed):
    res = smoothed
    tr = sim_log.streams["truth"]
    c = res.columns
    err = np.hypot(c["north_m"] - np.interp(c["t"], tr["t"], tr["north_m"]),
                   c["east_m"] - np.interp(c["t"], tr["t"], tr["east_m"]))
    assert err.mean() <= 0.3
    assert res.report["model"] == "ins"


def test_calibration_on_simulated_logs_removes_the_heading_swing(sim_log, smoothed):
    nav = smoothed.columns
    cal = magcal.calibrate_log(sim_log, nav=nav)
    assert cal.raw_swing_nT > 100
    assert cal.swing_nT <= 25.0
    m = sim_log.streams["mag"]
    raw = np.column_stack([m["bx_nT"], m["by_nT"], m["bz_nT"]])
    tot = np.linalg.norm(cal.apply(lowpass.lowpass(m["t"], raw)), axis=1)
    straight = (m["t"] > 125) & (m["t"] < 165)  # the straight leg after the circle
    assert np.std(tot[straight]) <= 25.0
