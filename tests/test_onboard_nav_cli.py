"""`fleetplan nav LOG_DIR --filter onboard --out NAV.csv` in a subprocess, as a user runs it."""

import numpy as np

from fleetplan.csvio import read_csv
from fleetplan.vlog import write_vlog
from tests.navlog_synth import bayview, horizontal_error, make_log


def test_replay_writes_nav_csv_matching_the_truth(run_cli, tmp_path):
    log = make_log(bayview(seed=21, laps=1))
    write_vlog(tmp_path / "auv1", log)
    proc = run_cli("nav", tmp_path / "auv1", "--filter", "onboard", "--out", tmp_path / "nav.csv",
                   timeout=120)
    assert proc.returncode == 0, proc.stderr
    nav = read_csv(tmp_path / "nav.csv", required=("t", "north_m", "east_m", "depth_m",
                                                    "heading_deg", "fixed"), monotonic="t")
    assert len(nav["t"]) == len(log.streams["compass"]["t"])
    assert horizontal_error(nav, log, 20.0).mean() < 1.0
    assert "wrote" in proc.stderr


def test_a_bad_log_is_one_message_naming_file_and_line_and_writes_nothing(run_cli, tmp_path):
    write_vlog(tmp_path / "auv1", make_log(bayview(seed=22, laps=1)))
    lines = (tmp_path / "auv1" / "ranges.csv").read_text().splitlines()
    lines[5] = lines[5].split(",")[0] + ",T1,not-a-number"
    (tmp_path / "auv1" / "ranges.csv").write_text("\n".join(lines) + "\n")
    proc = run_cli("nav", tmp_path / "auv1", "--out", tmp_path / "nav.csv", timeout=120)
    assert proc.returncode == 2
    assert "ranges.csv:6" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "nav.csv").exists()
    assert not list(tmp_path.glob(".nav.csv*"))


def test_a_log_without_compass_is_refused_by_name(run_cli, tmp_path):
    log = make_log(bayview(seed=23, laps=1))
    write_vlog(tmp_path / "auv1", log)
    (tmp_path / "auv1" / "compass.csv").unlink()
    proc = run_cli("nav", tmp_path / "auv1", "--out", tmp_path / "nav.csv", timeout=120)
    assert proc.returncode == 2
    assert "compass.csv" in proc.stderr


def test_replacing_an_existing_nav_csv_is_all_or_nothing(run_cli, tmp_path):
    write_vlog(tmp_path / "auv1", make_log(bayview(seed=24, laps=1)))
    out = tmp_path / "nav.csv"
    out.write_text("t,north_m\n0,0\n")
    proc = run_cli("nav", tmp_path / "auv1", "--out", out, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert np.asarray(read_csv(out, required=("t", "heading_deg"))["t"]).size > 100


def test_post_filter_is_reachable_from_the_same_command(run_cli, tmp_path):
    import pytest
    post = pytest.importorskip("fleetplan.nav.post")
    if not hasattr(post, "smooth_log"):
        pytest.skip("fleetplan.nav.post has no smooth_log yet")
    log = make_log(bayview(seed=25, laps=1))
    write_vlog(tmp_path / "auv1", log)
    proc = run_cli("nav", tmp_path / "auv1", "--filter", "post", "--out", tmp_path / "post.csv",
                   timeout=240)
    assert proc.returncode == 0, proc.stderr
    nav = read_csv(tmp_path / "post.csv", required=("t", "north_m", "east_m", "depth_m",
                                                     "heading_deg"))
    assert len(nav["t"]) > 100
