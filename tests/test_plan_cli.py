"""`fleetplan plan` and `fleetplan demo` as a user runs them: real files, real subprocesses."""

from __future__ import annotations

import json
import subprocess


from fleetplan.plan import read_plan
from tests.conftest import MISSIONS

BUNDLED = MISSIONS / "bundled"
TRACK = BUNDLED / "ship_track.csv"
SPEC_TEXT = (BUNDLED / "survey.toml").read_text()


def spec_file(tmp_path, old: str, new: str):
    assert old in SPEC_TEXT
    p = tmp_path / "survey.toml"
    p.write_text(SPEC_TEXT.replace(old, new))
    return p


def assert_refused(proc, out_dir, *words):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert not (out_dir / "plan.json").exists()
    assert not any(p.name.endswith(".partial") for p in out_dir.parent.iterdir())


def test_plan_writes_plan_json_and_exports_and_says_what_it_found_and_how_it_was_timed(run_cli, tmp_path):
    out = tmp_path / "plan"
    proc = run_cli("plan", TRACK, "--survey", BUNDLED / "survey.toml", "--out", out, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "passes found: 4" in proc.stdout and "vehicles: 7" in proc.stdout
    assert str(out / "plan.json") in proc.stdout
    plan = read_plan(out)
    assert len(plan.vehicles) == 7 and len(plan.passes) == 4
    doc = json.loads((out / "plan.json").read_text())
    assert doc["format"] == "fleetplan.plan/1"
    s = doc["summary"]
    assert s["duration_s"] > 0
    assert set(s["vehicles"]) == {v.name for v in plan.vehicles}
    assert all(v["distance_m"] > 0 and v["time_s"] > 0 and v["energy_j"] > 0 for v in s["vehicles"].values())
    for name in ("auv1.bhv", "auv1.plan", "auv1.waypoints", "schedule.csv", "plan.geojson", "plan.png"):
        assert (out / name).exists(), name
    # optimised by default when fleetplan.timing can; otherwise it says it fell back
    assert "timing:" in proc.stdout
    if s["timing"].startswith("optimised"):
        assert "timing: optimised" in proc.stdout
    else:
        assert "fell back to the closed-form plan" in proc.stdout


def test_heading_the_track_never_holds_is_refused(run_cli, tmp_path):
    spec = spec_file(tmp_path, "headings_deg = [0, 90, 180, 270]", "headings_deg = [0, 45]")
    out = tmp_path / "plan"
    proc = run_cli("plan", TRACK, "--survey", spec, "--out", out, "--no-optimise", timeout=60)
    assert_refused(proc, out, "no pass at heading 45°", "the track holds legs at", "90°")


def in_process(capsys, *args):
    """The CLI's own entry point in this process (cheaper than a subprocess; same code path)."""
    from fleetplan.cli import main
    code = main([str(a) for a in args])
    cap = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, cap.out, cap.err)


def test_track_too_short_for_the_passes_is_refused(capsys, tmp_path):
    lines = TRACK.read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[:3 + 700]) + "\n")     # the north leg and the first turn only
    spec = spec_file(tmp_path, "headings_deg = [0, 90, 180, 270]", "headings_deg = [0, 90]")
    out = tmp_path / "plan"
    proc = in_process(capsys, "plan", short, "--survey", spec, "--out", out, "--no-optimise")
    assert_refused(proc, out, "no pass at heading 90°", str(short))


def test_endurance_too_short_is_refused(run_cli, tmp_path):
    spec = spec_file(tmp_path, "endurance_s = 7200.0", "endurance_s = 900.0")
    out = tmp_path / "plan"
    proc = run_cli("plan", TRACK, "--survey", spec, "--out", out, "--no-optimise", timeout=60)
    assert_refused(proc, out, "endurance", "fleet.endurance_s", str(spec))


def test_area_the_passes_do_not_fit_in_is_refused(capsys, tmp_path):
    spec = spec_file(tmp_path, """polygon = [[47.989154, -116.543708], [47.989154, -116.526292],
           [48.000846, -116.52629], [48.000846, -116.54371]]""",
                     "polygon = [[47.9948, -116.5353], [47.9948, -116.5347], [47.9952, -116.5347], [47.9952, -116.5353]]")
    out = tmp_path / "plan"
    proc = in_process(capsys, "plan", TRACK, "--survey", spec, "--out", out, "--no-optimise")
    assert_refused(proc, out, "area.polygon", "does not fit in the operating area")


def test_demo_plans_the_bundled_mission_and_says_where_the_files_are(run_cli, tmp_path):
    proc = run_cli("demo", "--no-optimise", "--steps", "plan", timeout=120)  # default ./fleetplan-demo/plan; the dry run has its own tests
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "fleetplan-demo" / "plan"
    assert (out / "plan.json").exists() and (out / "plan.png").exists()
    assert "plan.json" in proc.stdout and "plan.png" in proc.stdout and "exports" in proc.stdout


def test_demo_out_is_the_demos_own_directory_and_nothing_is_written_beside_it(run_cli, tmp_path):
    mine = tmp_path / "work"
    mine.mkdir()
    (mine / "run").mkdir()                        # a user's own folder next to the demo's
    proc = run_cli("demo", "--no-optimise", "--steps", "plan", "--out", mine / "demo", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (mine / "demo" / "plan" / "plan.json").exists()
    assert sorted(p.name for p in mine.iterdir()) == ["demo", "run"]
    assert not any((mine / "run").iterdir())
