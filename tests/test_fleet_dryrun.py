"""The Zenoh dry run: simulator, one agent process per vehicle and the dispatcher, on loopback.

A short three-vehicle, three-pass mission (tests/fleet_fixtures.py) keeps the runs to tens of
seconds; the benchmark flies the bundled mission.
"""

import json
import threading
import time

import pytest

from fleetplan.bus import keys, messages
from fleetplan.bus.auth import Signer
from fleetplan.bus.session import open_session
from fleetplan.fleet.zenoh_dryrun import zenoh_dry_run
from tests.fleet_fixtures import free_endpoint, plan_small

ROGUE_KEY = bytes(range(7, 39))
NAV_FIELDS = ("name", "t", "north", "east", "depth", "heading_deg", "speed", "mode")


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    return plan_small(tmp_path_factory.mktemp("fleet_dryrun"))


def _names(plan_dir):
    return [v["name"] for v in json.loads((plan_dir / "plan.json").read_text())["vehicles"]]


@pytest.fixture(scope="module")
def late_run(plan_dir, tmp_path_factory):
    """The whole mission, the ship 60 s late at pass 2, an operator's console and a rogue on the endpoint."""
    out = tmp_path_factory.mktemp("late") / "run"
    ep = free_endpoint()
    box: dict = {}
    runner = threading.Thread(target=lambda: box.update(summary=zenoh_dry_run(
        plan_dir, out, endpoint=ep, fleet="trial", faults=["ship-late:60@2"], picture=False, timeout_s=240)))
    runner.start()
    seen: dict[str, dict] = {}
    acks = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:          # the simulator's router comes up first
        try:
            console = open_session(mode="client", connect=[ep])
            break
        except Exception:
            time.sleep(0.2)
    with console:
        def on_nav(sample):
            msg = json.loads(sample.payload.to_bytes())
            seen.setdefault(msg.get("name"), msg)

        sub = console.declare_subscriber(keys.all_vehicles("trial", "nav"), on_nav)
        while not seen and time.monotonic() < deadline:
            time.sleep(0.1)
        # the rogue: an unsigned ABORT, one signed with another key, a forged mission to everyone
        console.put(keys.fleet_cmd("trial"), json.dumps(messages.command("ABORT")).encode())
        console.put(keys.fleet_cmd("trial"), Signer(ROGUE_KEY, "trial", "dispatcher").sign(
            messages.command("ABORT"), t=0.0))
        for name in _names(plan_dir):
            forged = {"schema": "fleetplan.mission/1", "vehicle": name, "plan_id": "rogue", "bhv": "",
                      "epoch": "2026-06-15T08:57:52+00:00", "origin": {"lat": 0.0, "lon": 0.0}}
            for reply in console.get(keys.vehicle("trial", name, "mission"),
                                     payload=Signer(ROGUE_KEY, "trial", "dispatcher").sign(forged, t=0.0),
                                     timeout=5.0):
                if reply.ok is not None:
                    acks.append(json.loads(reply.ok.payload.to_bytes()))
        runner.join(300)
        sub.undeclare()
    assert "summary" in box, "the Zenoh dry run did not finish"
    return box["summary"], out, seen, acks


def test_ship_60_s_late_at_pass_2_is_absorbed_by_retiming(late_run):
    summary, _, _, _ = late_run
    assert summary["retimed"] and any(r["pass"] == 2 for r in summary["retimed"])
    assert summary["coverage"] >= 0.95


def test_summary_retimings_are_those_the_vehicles_applied_as_behaviour_updates(late_run):
    summary, out, _, _ = late_run
    # the summary's record is the modem's (complete when it is written), the dispatcher's agrees
    dispatched = json.loads((out / "dispatch.json").read_text())["retimed"]
    assert [(r["pass"], r["delta_s"]) for r in summary["retimed"]] == [(r["pass"], r["delta_s"]) for r in dispatched]
    for name, v in summary["vehicles"].items():
        # a link may lose a frame; every vehicle took most in, each as updates, none by a rebuild
        assert v["retimed"] >= len(summary["retimed"]) - 2, name
        events = [e["event"] for e in json.loads((out / "vehicles" / name / "agent.json").read_text())["events"]]
        applied = [e for e in events if e.startswith("re-timed:")]
        assert applied and all("behaviours updated" in e for e in applied), name


def test_rogue_abort_and_forged_mission_are_rejected_and_the_survey_completes(late_run):
    summary, _, _, acks = late_run
    assert acks and all(a["ok"] is False for a in acks)
    assert all(n >= 2 for n in summary["rejected_messages"].values())
    assert summary["missions_complete"] == summary["vehicles_total"]


def test_outside_session_sees_every_vehicles_nav_with_the_contract_fields(late_run, plan_dir):
    _, _, seen, _ = late_run
    assert set(seen) == set(_names(plan_dir))
    for msg in seen.values():
        assert msg["schema"] == "fleetplan.nav/1"
        assert all(f in msg for f in NAV_FIELDS)


def test_run_directory_is_the_in_process_layout_plus_the_fleets_record(late_run, plan_dir):
    summary, out, _, _ = late_run
    for f in ("plan.json", "ship.csv", "summary.json", "dispatch.json", "fleet.key"):
        assert (out / f).is_file(), f
    for name in _names(plan_dir):
        for f in ("truth.csv", "nav.csv", "mission.bhv", "meta.json", "compass.csv"):
            assert (out / "vehicles" / name / f).is_file(), (name, f)
    for k in ("coverage", "nav_error_m", "cross_track_m", "sim_s", "wall_s", "lost", "retimed"):
        assert k in summary
    assert (out / "fleet.key").stat().st_mode & 0o077 == 0


@pytest.fixture(scope="module")
def fault_run(plan_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "run"
    summary = zenoh_dry_run(plan_dir, out, fleet="faults", faults=["lose:auv2@250", "mute:auv3@240+40"],
                            picture=False, timeout_s=180, t_stop=330.0)
    return summary, out


def test_lost_vehicle_is_detected_within_5_s_with_its_uncovered_points_and_extra_pass(fault_run):
    summary, _ = fault_run
    lost = {x["vehicle"]: x for x in summary["lost"]}
    assert set(lost) == {"auv2"}
    assert 0.0 <= lost["auv2"]["t"] - 250.0 <= 5.0          # in sim time: the clock waits for liveliness
    assert lost["auv2"]["uncovered_points"] > 0
    assert lost["auv2"]["extra_passes"] and lost["auv2"]["extra_passes"][0]["points"] > 0


def test_muted_vehicle_carries_on_and_rejoins(fault_run):
    summary, out = fault_run
    events = [e["event"] for e in json.loads((out / "dispatch.json").read_text())["events"]]
    assert any(e.startswith("auv3 silent") for e in events)
    assert any(e.startswith("auv3 rejoined") for e in events)
    nav = (out / "vehicles" / "auv3" / "nav.csv").read_text().splitlines()
    t_last = float(nav[-1].split(",")[0])
    assert t_last > 300.0                       # flew on through the silence


@pytest.fixture(scope="module")
def late_run_without_formation(plan_dir, tmp_path_factory):
    """The same late-ship mission with formation keeping switched off in every agent."""
    import os

    out = tmp_path_factory.mktemp("late_noform") / "run"
    old = os.environ.get("FLEETPLAN_FORMATION")
    os.environ["FLEETPLAN_FORMATION"] = "off"
    try:
        summary = zenoh_dry_run(plan_dir, out, fleet="noform", faults=["ship-late:60@2"], picture=False,
                                timeout_s=240)
    finally:
        if old is None:
            os.environ.pop("FLEETPLAN_FORMATION", None)
        else:
            os.environ["FLEETPLAN_FORMATION"] = old
    return summary, out


def _line_spread_m(run_dir):
    """Mean along-track spread of the line abreast over every pass's measured span (true tracks
    against the plan as flown), in metres."""
    import numpy as np

    from fleetplan.fleet.collab import line_spread_m

    plan = json.loads((run_dir / "plan.json").read_text())
    tracks, planned = {}, {}
    for v in plan["vehicles"]:
        rows = [ln for ln in (run_dir / "vehicles" / v["name"] / "truth.csv").read_text().splitlines()
                if not ln.startswith("#")]
        d = np.genfromtxt(rows, delimiter=",", names=True)
        tracks[v["name"]] = (d["t"], d["north_m"], d["east_m"])
        planned[v["name"]] = tuple(np.array([w[k] for w in v["waypoints"]]) for k in ("t", "north", "east"))
    return float(np.mean([line_spread_m(tracks, p["vehicle_heading_deg"], p["t_measure"], p["t_run_out"],
                                        planned=planned) for p in plan["passes"]]))


def test_formation_keeping_tightens_the_line_on_the_passes_without_losing_coverage(late_run,
                                                                                  late_run_without_formation):
    (on, out_on, _, _), (off, out_off) = late_run, late_run_without_formation
    spread_on, spread_off = _line_spread_m(out_on), _line_spread_m(out_off)
    assert spread_on < 0.85 * spread_off, (spread_on, spread_off)
    assert on["coverage"] >= off["coverage"] and on["coverage"] >= 0.95
