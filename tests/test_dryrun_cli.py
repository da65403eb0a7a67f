"""`fleetplan dryrun` end to end: a real subprocess writes a whole run directory, or nothing."""

import json

import pytest

from fleetplan.dryrun import dry_run
from fleetplan.plan import write_plan
from fleetplan.rundir import read_rundir
from fleetplan.run_summary import summarise
from fleetplan.vlog import read_vlog
from tests.dryrun_fixtures import short_plan

TIMING_KEYS = {"wall_s", "x_real_time", "profile_s", "cpu_s", "x_real_time_cpu"}


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    import subprocess
    import sys
    root = tmp_path_factory.mktemp("dryrun")
    (root / "plan").mkdir()
    write_plan(root / "plan" / "plan.json", short_plan())
    proc = subprocess.run([sys.executable, "-m", "fleetplan", "dryrun", "plan", "--out", "run", "--seed", "4"],
                          cwd=root, capture_output=True, text=True, timeout=120)
    return root, proc


def test_dryrun_writes_every_file_of_the_run_directory(flown):
    root, proc = flown
    assert proc.returncode == 0, proc.stderr
    run = root / "run"
    for name in ("plan.json", "ship.csv", "summary.json", "run.png"):
        assert (run / name).is_file(), name
    for v in ("auv1", "auv2"):
        d = run / "vehicles" / v
        for name in ("meta.json", "nav.csv", "truth.csv", "compass.csv", "depth.csv", "ranges.csv",
                     "beacons.csv", "mag.csv", "mission.bhv", "helm.csv"):
            assert (d / name).is_file(), f"{v}/{name}"
        log = read_vlog(d)
        assert log.vehicle == v
        assert log.has("nav") and log.has("truth") and log.has("ranges")
    assert not list(root.glob(".run.*"))          # no staging directory left behind
    rd = read_rundir(run)
    assert set(rd.vehicles) == {"auv1", "auv2"}


def test_summary_names_its_figures_and_says_what_was_flown(flown):
    root, proc = flown
    s = json.loads((root / "run" / "summary.json").read_text())
    for key in ("coverage", "nav_error_m", "cross_track_m", "sim_s", "wall_s", "depth_excursions"):
        assert key in s
    for key in ("mean", "p95"):
        assert s["nav_error_m"][key] is not None and s["cross_track_m"][key] is not None
    assert 0.0 <= s["coverage"] <= 1.0
    assert s["missions_complete"] == 2
    assert set(s["vehicles"]) == {"auv1", "auv2"}
    assert "coverage" in proc.stdout


def test_a_seed_reproduces_the_run():
    a = summarise(dry_run(short_plan(1), seed=11))
    b = summarise(dry_run(short_plan(1), seed=11))
    strip = lambda s: {k: v for k, v in s.items() if k not in TIMING_KEYS}   # noqa: E731
    assert strip(a) == strip(b)


def test_missing_plan_directory_exits_2_with_one_line(run_cli, tmp_path):
    proc = run_cli("dryrun", tmp_path / "nowhere", "--out", tmp_path / "run", timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "nowhere" in lines[0]
    assert not (tmp_path / "run").exists()


def test_malformed_plan_exits_2_naming_the_file_and_writes_nothing(run_cli, tmp_path):
    (tmp_path / "plan").mkdir()
    (tmp_path / "plan" / "plan.json").write_text('{"format": "fleetplan.plan/1", "epoch": ')
    proc = run_cli("dryrun", tmp_path / "plan", "--out", tmp_path / "run", timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "plan.json" in lines[0]
    assert not (tmp_path / "run").exists()


def test_workers_2_writes_the_same_vehicle_logs_as_one_process(flown, run_cli):
    root, _ = flown
    proc = run_cli("dryrun", root / "plan", "--out", root / "run2", "--seed", "4", "--workers", "2",
                   "--no-picture", timeout=120)
    assert proc.returncode == 0, proc.stderr
    one, two = sorted((root / "run" / "vehicles").glob("*/nav.csv")), sorted((root / "run2" / "vehicles").glob("*/nav.csv"))
    assert [p.parent.name for p in one] == [p.parent.name for p in two] and one
    for a, b in zip(one, two):
        assert a.read_bytes() == b.read_bytes(), a.parent.name
    summary = json.loads((root / "run2" / "summary.json").read_text())
    assert summary["profile_s"]["agent_workers"] == 2


def test_workers_other_than_1_or_2_exits_2_naming_the_option_and_writes_nothing(run_cli, tmp_path):
    (tmp_path / "plan").mkdir()
    write_plan(tmp_path / "plan" / "plan.json", short_plan())
    proc = run_cli("dryrun", tmp_path / "plan", "--out", tmp_path / "run", "--workers", "3", timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--workers" in lines[0]
    assert not (tmp_path / "run").exists()


def test_the_paper_course_flies_from_its_mission_directory(run_cli, tmp_path):
    from pathlib import Path
    bayview = Path(__file__).resolve().parents[1] / "missions" / "bayview"
    proc = run_cli("dryrun", bayview, "--out", tmp_path / "run", "--laps", "1", "--ranges-every", "2",
                   "--no-picture", timeout=120)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["kind"] == "course" and s["missions_complete"] == 1
    assert s["nav_error_m"]["mean"] < 0.5                 # ranges every 2 s
    log = read_vlog(tmp_path / "run" / "vehicles" / "auv1")
    assert log.has("nav") and log.has("ranges") and len(set(log.streams["beacons"]["beacon"])) == 4
