"""`fleetplan mavlink upload|download|vehicle` as an operator runs them, in real subprocesses."""

import json
import subprocess
import sys
import time

from fleetplan.exports import wpl
from fleetplan.plan import write_plan
from tests.mavlink_helpers import free_udp_port
from tests.plan_fixtures import synthetic_plan


def _plan_dir(tmp_path):
    d = tmp_path / "plan"
    d.mkdir()
    plan = synthetic_plan()
    write_plan(d / "plan.json", plan)
    wpl.write(plan, None, d)
    return d


def _rows(path):
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    return [[float(v) for v in ln.split("\t")] for ln in lines[1:] if ln.strip()]


def test_upload_verifies_and_download_saves_what_the_vehicle_holds(tmp_path, run_cli):
    plan_dir = _plan_dir(tmp_path)
    port = free_udp_port()
    vehicle = subprocess.Popen([sys.executable, "-m", "fleetplan", "mavlink", "vehicle", str(plan_dir),
                                "--vehicle", "auv2", "--listen", f"udpin:127.0.0.1:{port}", "--duration", "20"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        up = run_cli("mavlink", "upload", plan_dir, "--vehicle", "auv2", "--device",
                     f"udpout:127.0.0.1:{port}", "--timeout", "8", timeout=30)
        out = tmp_path / "held.waypoints"
        down = run_cli("mavlink", "download", "--device", f"udpout:127.0.0.1:{port}", "--out", out,
                       "--timeout", "8", timeout=30)
    finally:
        vehicle.terminate()
        vehicle.wait(5)
    assert up.returncode == 0, up.stderr
    assert "loaded and verified" in up.stdout and "SUBMARINE" in up.stdout
    assert down.returncode == 0, down.stderr
    want, got = _rows(plan_dir / "auv2.waypoints"), _rows(out)
    assert len(want) == len(got)
    for a, b in zip(want, got):
        assert a[:4] == b[:4]
        # degrees rounded to 1e-7 on the wire, then to mavwp's 6 decimals
        assert max(abs(x - y) for x, y in zip(a[4:11], b[4:11])) <= 0.55e-6 + 1e-9


def test_upload_with_no_vehicle_on_the_link_says_so_and_exits_1(tmp_path, run_cli):
    plan_dir = _plan_dir(tmp_path)
    t0 = time.monotonic()
    r = run_cli("mavlink", "upload", plan_dir, "--vehicle", "auv1", "--device",
                f"udpout:127.0.0.1:{free_udp_port()}", "--timeout", "1", timeout=30)
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "no vehicle heartbeat" in r.stderr
    assert time.monotonic() - t0 < 15


def test_a_vehicle_not_in_the_plan_is_a_user_error(tmp_path, run_cli):
    plan_dir = _plan_dir(tmp_path)
    r = run_cli("mavlink", "upload", plan_dir, "--vehicle", "auv9", "--device", "udpout:127.0.0.1:9", timeout=30)
    assert r.returncode == 2 and "auv9" in r.stderr and "plan.json" in r.stderr


def test_a_mixed_dry_run_writes_the_run_directory_with_the_mavlink_vehicles_missions(tmp_path, run_cli):
    plan_dir = _plan_dir(tmp_path)
    out = tmp_path / "run"
    r = run_cli("mavlink", "dryrun", plan_dir, "--mavlink", "auv2", "--out", out, "--no-picture", timeout=60)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["vehicles"]) == {"auv1", "auv2"} and "coverage" in summary
    assert (out / "vehicles" / "auv2" / "mission.waypoints").read_text().startswith("QGC WPL 110")
    assert (out / "vehicles" / "auv2" / "truth.csv").exists()
    assert (out / "vehicles" / "auv1" / "mission.bhv").read_text().strip()
