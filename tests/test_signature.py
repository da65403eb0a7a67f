"""The signature: ship-frame placement, ambient from the same pass, gridding, headings, dipoles."""

import io

import numpy as np
import pytest

from fleetplan import dipoles, signature
from fleetplan.commands.process import process
from fleetplan.csvio import read_csv
from fleetplan.track import LocalTrack
from tests.postdata_synth import ShipModel, earth_field, make_run, true_anomaly


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    make_run(run, vehicles=3, headings=(0.0, 180.0), seed=1, run_m=160.0)
    out = tmp_path_factory.mktemp("out")
    result = process(run, out, jobs=2, plots=False, stream=io.StringIO())
    return run, out, result


def errors(out, column="b_anomaly_nT"):
    sig = read_csv(out / "signature.csv", required=("pass", "heading_deg", "x", "y", "depth", column))
    ship = ShipModel()
    res = []
    for p in sorted(set(sig["pass"])):
        s = sig["pass"] == p
        tru = true_anomaly(ship, sig["heading_deg"][s][0], np.column_stack([sig["x"][s], sig["y"][s], sig["depth"][s]]))
        res.append((sig[column][s] - tru, np.abs(tru).max()))
    return res


def test_signature_rms_error_is_under_two_percent_of_the_peak(processed):
    _, out, _ = processed
    for err, peak in errors(out):
        assert np.sqrt(np.mean(err ** 2)) <= 0.02 * peak


def test_dipole_reduction_to_the_grid_point_beats_plain_local_averaging(processed):
    # vehicles fly tens of centimetres off their lanes: moving each sample to its grid point helps
    _, out, _ = processed
    corrected = [np.sqrt(np.mean(e ** 2)) for e, _ in errors(out)]
    local = [np.sqrt(np.mean(e ** 2)) for e, _ in errors(out, "b_anomaly_local_nT")]
    assert np.mean(corrected) < np.mean(local)


def test_every_grid_point_within_tolerance_is_reported(processed):
    _, _, result = processed
    assert result["coverage"] >= 0.95
    assert all(r["n_samples"] > 0 for r in result["rows"] if r["within_tolerance"])


def test_ship_frame_uses_the_recorded_heading_and_position():
    ship = LocalTrack(t=np.array([0.0, 10.0]), north=np.array([0.0, 0.0]), east=np.array([0.0, 20.0]),
                      heading_deg=np.array([90.0, 90.0]))
    # a point 5 m north of the ship at t=5 (ship at east 10, heading east): 5 m to port
    x, y, h = signature.ship_frame(np.array([5.0]), np.array([5.0]), np.array([13.0]), ship)
    assert x[0] == pytest.approx(3.0) and y[0] == pytest.approx(-5.0) and h[0] == pytest.approx(90.0)


def test_ambient_follows_the_reference_magnetometer_drift():
    t = np.linspace(0, 600, 601)
    drift = 30 * np.sin(t / 100)
    total = 52_000 + 300 + drift      # the site differs from the reference station by 300 nT
    far = (t < 150) | (t > 450)
    amb, info = signature.ambient_fit(t, total, far, (t, 52_000 + drift))
    assert info["method"].startswith("reference")
    assert np.max(np.abs(amb - total)) < 1e-6


def test_ambient_without_a_reference_is_a_trend_through_far_samples_on_both_sides():
    t = np.linspace(0, 600, 601)
    total = 52_000 + 0.05 * t
    total[280:320] += 800            # the ship
    far = (t < 150) | (t > 450)
    amb, info = signature.ambient_fit(t, total, far, None)
    assert "linear" in info["method"]
    assert np.max(np.abs(amb[280:320] - (52_000 + 0.05 * t[280:320]))) < 1.0


def test_north_south_sum_and_difference_separate_permanent_and_induced():
    rows = []
    for p, sign in ((0, 1.0), (1, -1.0)):
        for x in (-2.0, 0.0, 2.0):
            perm, ind = 100 * x, 40.0
            rows.append({"pass": p, "x": x, "y": 0.0, "depth": 10.0, "b_anomaly_nT": perm + sign * ind})
    comp = signature.compare_headings(rows, {0: 0.0, 1: 180.0})
    for c in comp:
        assert c["ns_half_sum_nT"] == pytest.approx(100 * c["x"])
        assert c["ns_half_diff_nT"] == pytest.approx(40.0)


def test_dipole_model_predicts_the_signature_at_other_depths():
    ship = ShipModel()
    rng = np.random.default_rng(0)
    xs = np.linspace(-50, 50, 200)
    pts = np.concatenate([np.column_stack([xs, np.full(xs.size, y), 10 + rng.normal(0, 0.2, xs.size)])
                          for y in np.arange(-9, 10, 3.0)])
    a = true_anomaly(ship, 0.0, pts) + rng.normal(0, 5, len(pts))
    u = dipoles.earth_dir_ship(earth_field(), 0.0)
    model = dipoles.fit(pts, a, u, float(np.linalg.norm(earth_field())),
                        dipoles.keel_line(ship.length_m, ship.draft_m / 2))
    deep = np.column_stack([xs, np.zeros(xs.size), np.full(xs.size, 20.0)])
    tru = true_anomaly(ship, 0.0, deep)
    assert np.sqrt(np.mean((model.anomaly(deep) - tru) ** 2)) <= 0.05 * np.abs(tru).max()


def test_pass_windows_never_overlap(processed):
    run, _, _ = processed
    from fleetplan.plan import read_plan
    plan = read_plan(run / "plan.json")
    for v in plan.vehicles:
        w = sorted(signature.pass_windows(plan, v.name).values())
        assert all(a[1] <= b[0] for a, b in zip(w, w[1:]))


def test_a_track_crossing_the_support_diagonally_does_not_extrapolate():
    # one vehicle's samples on a line at 25 degrees to x: no gradient across it can be known
    s = np.linspace(-0.9, 0.9, 15)
    dx, dy = s * np.cos(0.44), -0.75 + s * np.sin(0.44)
    v = -100.0 + 5.0 * s
    w = np.ones_like(s)
    assert signature._local_linear(dx, dy, v, w, 1.0) == pytest.approx(-100.0 + 5.0 * 0.75 * np.sin(0.44), abs=0.05)


def test_grid_leaves_out_samples_far_off_the_point_depth():
    from fleetplan.plan import GridPoint
    t = np.linspace(0, 1, 20)
    deep = signature.PassSamples(0, 0.0, "auv1", 0, t, np.linspace(-0.5, 0.5, 20), np.zeros(20), np.full(20, 10.0),
                                 np.full(20, 50_100.0), np.full(20, 100.0), np.zeros(20, bool))
    shallow = signature.PassSamples(0, 0.0, "auv2", 0, t, np.linspace(-0.5, 0.5, 20), np.zeros(20), np.full(20, 2.0),
                                    np.full(20, 80_000.0), np.full(20, 30_000.0), np.zeros(20, bool))
    rows = signature.grid_pass([deep, shallow], [GridPoint(0, 0, "auv1", 0.0, 0.0, 10.0, 0.0)], radius_m=1.0,
                               position_tolerance_m=1.0, depth_tolerance_m=1.0, model=None)
    assert rows[0]["n_samples"] == 20 and rows[0]["b_anomaly_nT"] == pytest.approx(100.0)
