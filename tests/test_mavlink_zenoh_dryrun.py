"""A mixed fleet dry-run over Zenoh as separate processes: native agents in lockstep with the
simulator, two vehicles speaking MAVLink from the simulator (one over UDP, one over TCP, on
127.0.0.1) through a `fleetplan mavlink bridge --sim` process each, all driven by one dispatcher.

The small three-vehicle mission (tests/fleet_fixtures.py) keeps a run near 30 s; its all-native
Zenoh run covers the whole grid (tests/test_fleet_dryrun.py, bench_fleet.py).
"""

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from fleetplan.bus import keys
from fleetplan.bus.session import open_session
from fleetplan.csvio import read_csv
from fleetplan.fleet.zenoh_dryrun import zenoh_dry_run
from tests.fleet_fixtures import free_endpoint, plan_small

NAV_FIELDS = ("name", "t", "north", "east", "depth", "heading_deg", "speed", "mode")
MAVLINK = {"auv2": "udp", "auv3": "tcp"}


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    return plan_small(tmp_path_factory.mktemp("mavlink_zenoh"))


@pytest.fixture(scope="module")
def mixed_run(plan_dir, tmp_path_factory):
    """The whole small mission with auv2 (UDP) and auv3 (TCP) as MAVLink vehicles, watched
    from an outside Zenoh session (client mode, explicit endpoint, no multicast scouting)."""
    out = tmp_path_factory.mktemp("mixed") / "run"
    ep = free_endpoint()
    box: dict = {}

    def run():
        try:
            box["summary"] = zenoh_dry_run(plan_dir, out, endpoint=ep, fleet="mixed", mavlink=MAVLINK,
                                           picture=False, timeout_s=120)
        except Exception as exc:       # reported by the assertion below, not lost in the thread
            box["error"] = exc

    runner = threading.Thread(target=run, daemon=True)
    runner.start()
    seen: dict[str, list] = {}
    console = None
    deadline = time.monotonic() + 60
    while console is None and time.monotonic() < deadline and runner.is_alive():
        try:
            console = open_session(mode="client", connect=[ep])
        except Exception:
            time.sleep(0.2)
    assert console is not None, f"no router on {ep}: {box.get('error')}"
    with console:
        def on_nav(sample):
            msg = json.loads(sample.payload.to_bytes())
            seen.setdefault(msg.get("name"), []).append(msg)

        sub = console.declare_subscriber(keys.all_vehicles("mixed", "nav"), on_nav)
        runner.join(150)
        sub.undeclare()
    assert "summary" in box, f"the mixed Zenoh dry run did not finish: {box.get('error')}"
    return box["summary"], out, seen


def test_mixed_fleet_covers_the_grid_as_the_all_native_run_does(mixed_run):
    summary, _, _ = mixed_run
    assert summary["transport"] == "zenoh"
    assert summary["missions_complete"] == summary["vehicles_total"] == 3
    assert summary["coverage"] >= 0.95
    for name in MAVLINK:
        assert summary["vehicles"][name]["coverage"] >= 0.95, name
    assert summary["lost"] == []


def test_mavlink_vehicles_nav_reaches_an_outside_session_like_native_ones(mixed_run):
    _, _, seen = mixed_run
    assert set(seen) == {"auv1", "auv2", "auv3"}
    for name, msgs in seen.items():
        assert all(m["schema"] == "fleetplan.nav/1" and all(f in m for f in NAV_FIELDS) for m in msgs), name
        assert any(m["mode"] == "active" for m in msgs), name
    for name in MAVLINK:
        assert all(m.get("source") == "mavlink" for m in seen[name])
        # reported in sim time, through the mission: from the start to past the last pass
        ts = [m["t"] for m in seen[name]]
        assert max(ts) - min(ts) > 600.0, name


def test_mavlink_vehicles_fly_the_mission_uploaded_over_their_link(mixed_run, plan_dir):
    from fleetplan.mavlink.download import read_wpl

    summary, out, _ = mixed_run
    for name, kind in MAVLINK.items():
        rec = summary["mavlink"][name]
        assert rec["device"].startswith("udpin:127.0.0.1:" if kind == "udp" else "tcpin:127.0.0.1:")
        assert rec["uploads"] >= 1 and rec["t_mission_start"] is not None
        assert rec["speed_commands"] > 0                 # the bridge's schedule keeper, over MAVLink
        held = read_wpl(out / "vehicles" / name / "mission.waypoints")
        planned = read_wpl(plan_dir / f"{name}.waypoints")
        assert len(held) == len(planned) == rec["items_held"]
        assert [h.command for h in held] == [p.command for p in planned]
        lat = np.array([[h.lat, p.lat, h.lon, p.lon, h.z, p.z] for h, p in zip(held, planned)])
        assert np.abs(lat[:, 0] - lat[:, 1]).max() < 2e-6 and np.abs(lat[:, 2] - lat[:, 3]).max() < 2e-6
        assert np.abs(lat[:, 4] - lat[:, 5]).max() < 1e-3


def test_mavlink_vehicles_logs_are_in_the_run_directory_like_native_ones(mixed_run):
    summary, out, _ = mixed_run
    for name in ("auv1", "auv2", "auv3"):
        for f in ("truth.csv", "nav.csv", "compass.csv", "meta.json", "mission.bhv"):
            assert (out / "vehicles" / name / f).is_file(), (name, f)
    for name in MAVLINK:
        assert summary["vehicles"][name]["source"] == "mavlink"
        cols = ("t", "north_m", "east_m")
        nav = read_csv(out / "vehicles" / name / "nav.csv", required=cols)
        truth = read_csv(out / "vehicles" / name / "truth.csv", required=cols)
        n = np.interp(nav["t"], truth["t"], truth["north_m"])
        e = np.interp(nav["t"], truth["t"], truth["east_m"])
        # the autopilot's estimate (the native filter) within a few metres of the truth
        assert np.percentile(np.hypot(nav["north_m"] - n, nav["east_m"] - e), 95) < 3.0
    logs = {p.name for p in (out / "logs").iterdir()}
    assert {"sim.log", "dispatcher.log", "auv2.log", "auv3.log"} <= logs
    assert "loaded and verified" in (out / "logs" / "auv2.log").read_text()


def test_mixed_run_is_the_same_in_sim_time_whatever_the_wall_clock_did(mixed_run, plan_dir, tmp_path):
    """A second run, stopped at 200 s of sim time (first pass included), flies every vehicle,
    native or MAVLink, exactly as the first did up to then: the MAVLink links are in the
    lockstep (TIMESYNC handshakes each second, the start held at the launch time)."""
    _, out, _ = mixed_run
    zenoh_dry_run(plan_dir, tmp_path / "short", fleet="mixed2", mavlink=MAVLINK, picture=False, timeout_s=90,
                  t_stop=200.0)
    cols = ("t", "north_m", "east_m", "depth_m")
    for name in ("auv1", "auv2", "auv3"):
        a = read_csv(out / "vehicles" / name / "truth.csv", required=cols)
        b = read_csv(tmp_path / "short" / "vehicles" / name / "truth.csv", required=cols)
        k = int(np.searchsorted(b["t"], 195.0))
        assert k > 1000 and np.array_equal(a["t"][:k], b["t"][:k]), name
        for c in cols[1:]:
            assert np.abs(a[c][:k] - b[c][:k]).max() < 1e-6, (name, c)


def test_a_lost_mavlink_vehicle_is_reported_by_its_stopped_heartbeat(plan_dir, tmp_path):
    summary = zenoh_dry_run(plan_dir, tmp_path / "run", fleet="mlost", mavlink={"auv2": "udp"},
                            faults=["lose:auv2@60"], picture=False, timeout_s=90, t_stop=90.0)
    lost = {x["vehicle"]: x for x in summary["lost"]}
    assert set(lost) == {"auv2"}
    # the clock is held while the bridge misses heartbeats (wall time): reported in sim time at once
    assert 0.0 <= lost["auv2"]["t"] - 60.0 <= 5.0
    assert lost["auv2"]["uncovered_points"] > 0


@pytest.mark.parametrize("argv, words", [
    (["dryrun", "{plan}", "--out", "{out}", "--transport", "zenoh", "--mavlink", "auv9"], "no vehicle 'auv9'"),
    (["dryrun", "{plan}", "--out", "{out}", "--transport", "zenoh", "--mavlink", "auv2=serial"], "udp or tcp"),
    (["dryrun", "{plan}", "--out", "{out}", "--mavlink", "auv2"], "--transport zenoh"),
    (["sim", "{plan}", "--fleet", "f", "--listen", "tcp/127.0.0.1:1", "--out", "{out}", "--mavlink", "auv2"],
     "NAME=CONNECTION"),
])
def test_bad_mavlink_arguments_end_with_one_line_and_status_2(plan_dir, tmp_path, argv, words):
    args = [a.format(plan=plan_dir, out=tmp_path / "run") for a in argv]
    p = subprocess.run([sys.executable, "-m", "fleetplan", *args], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert words in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()
