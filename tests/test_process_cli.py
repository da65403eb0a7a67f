"""`fleetplan process` and `fleetplan calibrate` as a user runs them: real files, real subprocesses."""

import json

import numpy as np
import pytest

from fleetplan.csvio import read_csv, write_csv
from tests.postdata_synth import make_run

SIGNATURE_COLUMNS = ("pass", "heading_deg", "lane", "x", "y", "depth", "b_total_nT", "b_anomaly_nT", "n_samples")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    make_run(d, vehicles=2, headings=(0.0, 180.0), seed=2, run_m=160.0)
    return d


def test_process_writes_every_output(run_cli, run_dir, tmp_path):
    out = tmp_path / "out"
    proc = run_cli("process", run_dir, "--out", out, timeout=120)
    assert proc.returncode == 0, proc.stderr
    sig = read_csv(out / "signature.csv", required=SIGNATURE_COLUMNS)
    assert len(sig["pass"]) > 0 and np.all(sig["n_samples"] > 0)
    cal = json.loads((out / "calibration.json").read_text())
    for name in ("auv1", "auv2"):
        assert np.array(cal[name]["gain"]).shape == (3, 3) and len(cal[name]["offset"]) == 3
        assert cal[name]["residual_nT"] < 20
        nav = read_csv(out / "nav" / f"{name}.csv", required=("t", "north_m", "east_m", "depth_m", "heading_deg"))
        assert len(nav["t"]) > 100
    assert (out / "map_000.png").stat().st_size > 1000 and (out / "map_180.png").exists()
    read_csv(out / "headings.csv", required=("x", "y", "ns_half_sum_nT", "ns_half_diff_nT"))
    read_csv(out / "predicted_15m.csv", required=("pass", "x", "y", "depth", "b_anomaly_nT"))
    report = json.loads((out / "report.json").read_text())
    assert report["coverage"] > 0.9
    assert "coverage" in proc.stdout


def test_a_bad_run_directory_is_one_line_and_nothing_written(run_cli, tmp_path):
    bad = tmp_path / "bad"
    (bad / "vehicles").mkdir(parents=True)
    (bad / "plan.json").write_text("{not json")
    out = tmp_path / "out"
    proc = run_cli("process", bad, "--out", out, timeout=60)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "plan.json" in proc.stderr
    assert not out.exists()


def test_gaps_saturation_and_a_missing_stream_are_processed_and_reported(run_cli, tmp_path):
    run = tmp_path / "run"
    make_run(run, vehicles=2, headings=(0.0, 180.0), seed=4, run_m=160.0, drop_streams=("imu",), declination_in_meta=False,
             with_reference=False)
    mag_path = run / "vehicles" / "auv2" / "mag.csv"
    mag = read_csv(mag_path, required=("t", "bx_nT", "by_nT", "bz_nT"))
    t = mag["t"]
    keep = (t < 400) | (t > 410)                       # a recording gap
    mag = {k: v[keep] for k, v in mag.items()}
    clip = (mag["t"] > 100) & (mag["t"] < 102)
    mag["bz_nT"][clip] = 100_000.0                     # the range's limit
    write_csv(mag_path, mag)
    out = tmp_path / "out"
    proc = run_cli("process", run, "--out", out, "--no-plots", timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    v2 = report["vehicles"]["auv2"]
    assert "imu" in v2["missing_streams"] and v2["nav_model"] == "kinematic"
    assert v2["saturated_samples"] == int(clip.sum())
    assert any(a < 400.1 and b > 409.9 for a, b in v2["mag_gaps"])
    assert v2["declination_source"] == "IGRF"
    assert not report["reference_magnetometer"]
    assert "missing imu" in proc.stdout and "saturated" in proc.stdout
    sig = read_csv(out / "signature.csv", required=("b_anomaly_nT",))
    assert np.isfinite(sig["b_anomaly_nT"]).all()


def test_calibrate_prints_and_writes_calibration_json(run_cli, run_dir, tmp_path):
    out = tmp_path / "cal.json"
    proc = run_cli("calibrate", run_dir, "--out", out, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "auv1" in proc.stdout and "swing" in proc.stdout
    cal = json.loads(out.read_text())
    assert set(cal) == {"auv1", "auv2"}
    assert all(c["swing_nT"] <= 25 for c in cal.values())


def test_calibrate_on_a_log_without_a_circle_says_so(run_cli, tmp_path):
    d = tmp_path / "straight"
    make_run(d, vehicles=1, headings=(0.0,), seed=5, circle_s=0.0)
    proc = run_cli("calibrate", d / "vehicles" / "auv1", "--out", tmp_path / "c.json", timeout=60)
    assert proc.returncode == 2
    assert "circle" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
