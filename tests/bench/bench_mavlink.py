"""Benchmark: MAVLink vehicles in the fleet.

1. Mission upload + read-back + compare of the bundled mission's longest vehicle mission to the
   simulated vehicle over UDP loopback: clean, with 5 % of items lost in transit, and with a
   legacy (MISSION_REQUEST) vehicle; and the bytes on the link, for a radio's time at 57,600 baud.
2. Lost-vehicle latency: heartbeat stopped -> `lost` status on Zenoh (real session, loopback).
3. Keeping time by speed: the bundled plan flown headless by the simulated autopilot's
   kinematics, without and with the bridge's schedule keeper: position error against the plan's
   schedule and grid coverage (fleetplan.run_summary.grid_metrics, the dry run's definition).
4. A mixed fleet in process (fleetplan.mavlink.mixed): the dry run all native, and with three
   vehicles flown by the autopilot's guidance over their MAVLink missions + the schedule keeper,
   in the same sim_stub world (current, dynamics, sensors, navigation filter).
5. A mixed fleet over Zenoh as separate processes (fleetplan.fleet.zenoh_dryrun with
   `mavlink=`): the Zenoh dry run all native, then with vehicles served over real MAVLink links
   (UDP and TCP on 127.0.0.1) by the simulator and a bridge process each; coverage and x real
   time of both, on the small three-vehicle mission (tests/fleet_fixtures.py; also with the ship
   60 s late at pass 2, so that re-timings go over the links) or, with `--bundled`, the bundled
   seven-vehicle one.

Run: python tests/bench/bench_mavlink.py   (writes tests/bench/results/mavlink.json)
     python tests/bench/bench_mavlink.py --only mixed_zenoh [--bundled]   (that part alone, merged in)
"""

from __future__ import annotations

import functools
import json
import random
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import fleetplan.mavlink  # noqa: E402,F401
from fleetplan.bus import keys  # noqa: E402
from fleetplan.bus.auth import Signer  # noqa: E402
from fleetplan.bus.session import open_session  # noqa: E402
from fleetplan.clock import WallClock  # noqa: E402
from fleetplan.mavlink.link import Link  # noqa: E402
from fleetplan.mavlink.mission_items import plan_mission  # noqa: E402
from fleetplan.mavlink.flight import fly_plan_vehicle  # noqa: E402
from fleetplan.mavlink.telemetry import TelemetryPublisher  # noqa: E402
from fleetplan.mavlink.upload import load_mission  # noqa: E402
from fleetplan.mavlink.vehicle import MissionServer  # noqa: E402
from fleetplan.run_summary import grid_metrics  # noqa: E402
from tests.mavlink_helpers import LossyServer, free_tcp_port, sim_vehicle  # noqa: E402

MISSIONS = ROOT / "missions" / "bundled"
ITEM_INT_BYTES = 12 + 37 + 2 + 1     # MAVLink 2 header + MISSION_ITEM_INT payload (max) + CRC
REQUEST_BYTES = 12 + 5 + 2


def bundled_plan():
    from fleetplan.planner import make_plan
    from fleetplan.spec import load_spec
    from fleetplan.tracks import read_track
    return make_plan(read_track(MISSIONS / "ship_track.csv"), load_spec(MISSIONS / "survey.toml"))


def upload_times(items, repeats=3) -> dict:
    out = {}
    lose = set(random.Random(1).sample(range(1, len(items)), len(items) // 20))
    cases = {"clean": MissionServer,
             "5pct_items_lost": lambda send, **kw: LossyServer(send, lose=lose, request_timeout_s=0.2, **kw),
             "legacy_request": functools.partial(MissionServer, legacy_requests=True)}
    for name, factory in cases.items():
        walls = []
        for _ in range(repeats):
            with sim_vehicle(server_factory=factory) as (dev, sub):
                link = Link.open(dev)
                link.wait_vehicle(5)
                t0 = time.perf_counter()
                report = load_mission(link, items)
                walls.append(time.perf_counter() - t0)
                link.close()
        out[name] = {"items": len(items), "wall_s_median": round(float(np.median(walls)), 3),
                     "verified": report.verified, "rerequested": report.upload.rerequested}
    # upload: count + n items + n requests + ack; verify: the same again the other way
    link_bytes = 2 * len(items) * (ITEM_INT_BYTES + REQUEST_BYTES) + 4 * 30
    out["link_bytes_upload_and_verify"] = link_bytes
    out["radio_57600_baud_s_estimate"] = round(link_bytes * 10 / 57600, 1)
    return out


def lost_latency(trials=3) -> dict:
    lat = []
    for _ in range(trials):
        ep = f"tcp/127.0.0.1:{free_tcp_port()}"
        with sim_vehicle() as (dev, sub), open_session(listen=[ep]) as a, open_session(connect=[ep]) as b:
            got = threading.Event()
            sub_ = a.declare_subscriber(keys.vehicle("bench", "auv1", "status"),
                                        lambda s: got.set() if b'"lost"' in bytes(s.payload.to_bytes()) else None)
            link = Link.open(dev)
            link.wait_vehicle(5)
            from fleetplan.geodesy import Origin
            pub = TelemetryPublisher(link, "auv1", session=b, fleet="bench", signer=Signer(b"k" * 32, "bench", "auv1"),
                                     clock=WallClock(time.time()), origin=Origin(0.0, 0.0)).start()
            time.sleep(1.5)
            t0 = time.perf_counter()
            sub.silent.set()
            got.wait(10)
            lat.append(time.perf_counter() - t0)
            pub.stop()
            sub_.undeclare()
            link.close()
    return {"trials": trials, "lost_after_s": [round(x, 2) for x in lat], "threshold_s": 3.0}


def schedule_keeping(plan) -> dict:
    st = plan.ship_track
    ship = {"t": st.t, "north_m": st.north, "east_m": st.east, "heading_deg": st.heading_deg}
    out = {}
    for keeper in (False, True):
        truth, errs, ends, meas = {}, [], [], []
        t0 = time.perf_counter()
        for v in plan.vehicles:
            tr = fly_plan_vehicle(plan, v.name, keep_schedule=keeper)
            truth[v.name] = tr
            pn, pe, _ = v.position_at(tr["t"])
            errs.append(np.hypot(tr["north_m"] - pn, tr["east_m"] - pe))
            measuring = np.array([v.leg_at(t).leg == "measure" for t in tr["t"]])
            meas.append(errs[-1][measuring])
            ends.append(tr["t"][-1] - v.waypoints[-1].t)
        gm = grid_metrics(plan, truth, ship)["vehicles"]
        n = sum(r["n"] for r in gm.values())
        c = sum(r["covered"] for r in gm.values())
        e = np.concatenate(errs)
        m = np.concatenate(meas)
        out["with_keeper" if keeper else "open_loop"] = {
            "coverage": round(c / n, 4), "schedule_error_m": {"mean": round(float(e.mean()), 2),
                                                            "p95": round(float(np.percentile(e, 95)), 2),
                                                            "max": round(float(e.max()), 2)},
            "measure_legs_schedule_error_m": {"mean": round(float(m.mean()), 2),
                                              "p95": round(float(np.percentile(m, 95)), 2)},
            "finish_vs_plan_s": {"min": round(min(ends), 1), "max": round(max(ends), 1)},
            "wall_s": round(time.perf_counter() - t0, 1)}
    return out


def mixed_in_process(plan, mavlink=("auv2", "auv4", "auv6"), seed=0) -> dict:
    """The in-process dry run all native, then with some vehicles flown by the autopilot's
    guidance over their MAVLink mission (fleetplan.mavlink.mixed): same world, current, dynamics,
    sensors and navigation filter; judged by the dry run's summary (fleetplan.run_summary)."""
    from fleetplan.mavlink.mixed import mixed_dry_run
    from fleetplan.run_summary import summarise

    out = {"seed": seed, "mavlink_vehicles": list(mavlink)}
    for label, names in (("all_native", ()), ("mixed", mavlink)):
        t0 = time.perf_counter()
        s = summarise(mixed_dry_run(plan, set(names), seed=seed))
        out[label] = {"coverage": s["coverage"], "cross_track_m": s.get("cross_track_m"),
                      "nav_error_m": s.get("nav_error_m"),
                      "coverage_per_vehicle": {n: v.get("coverage") for n, v in s["vehicles"].items()},
                      "wall_s": round(time.perf_counter() - t0, 1)}
    return out


def mixed_zenoh(bundled: bool = False, seed: int = 0) -> dict:
    """All-native vs mixed Zenoh dry runs of one plan, each a fresh set of processes."""
    import os
    import tempfile

    from fleetplan.fleet.zenoh_dryrun import zenoh_dry_run
    from fleetplan.plan import write_plan

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        if bundled:
            plan = bundled_plan()
            plan_dir = d / "plan"
            plan_dir.mkdir()
            write_plan(plan_dir / "plan.json", plan)
            mavlink = {"auv2": "udp", "auv4": "tcp", "auv6": "udp"}
        else:
            from tests.fleet_fixtures import plan_small
            plan_dir = plan_small(d)
            mavlink = {"auv2": "udp", "auv3": "tcp"}
        out = {"mission": "bundled" if bundled else "small (tests/fleet_fixtures.py)", "seed": seed,
               "mavlink_vehicles": mavlink, "cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]}
        runs = [("all_native", None, []), ("mixed", mavlink, [])]
        if not bundled:        # and with the ship 60 s late at pass 2: re-timings over the links
            runs += [("all_native_ship_late", None, ["ship-late:60@2"]), ("mixed_ship_late", mavlink, ["ship-late:60@2"])]
        for label, mv, faults in runs:
            t0 = time.perf_counter()
            s = zenoh_dry_run(plan_dir, d / label, fleet=f"bench{label.replace('_', '')}", seed=seed, mavlink=mv,
                              faults=faults, picture=False, timeout_s=1800)
            out[label] = {"coverage": s["coverage"], "missions_complete": s["missions_complete"],
                          "vehicles_total": s["vehicles_total"], "sim_s": s["sim_s"], "wall_s": s["wall_s"],
                          "x_real_time": s["x_real_time"], "process_wall_s": round(time.perf_counter() - t0, 1),
                          "coverage_per_vehicle": {n: v.get("coverage") for n, v in s["vehicles"].items()},
                          "nav_error_m": s.get("nav_error_m"), "lost": s.get("lost"),
                          "retimed": len(s.get("retimed", [])), "faults": faults}
            if mv:
                out[label]["mavlink"] = {n: {k: r[k] for k in ("device", "items_held", "uploads",
                                                               "speed_commands", "t_mission_start", "syncs")}
                                         for n, r in s.get("mavlink", {}).items()}
    out["coverage_mixed_minus_native"] = round(out["mixed"]["coverage"] - out["all_native"]["coverage"], 4)
    return out


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=("mixed_zenoh",), default=None)
    ap.add_argument("--bundled", action="store_true", help="mixed_zenoh on the bundled mission")
    args = ap.parse_args()
    out = ROOT / "tests" / "bench" / "results" / "mavlink.json"
    if args.only == "mixed_zenoh":
        results = json.loads(out.read_text()) if out.exists() else {}
        results["mixed_zenoh_bundled" if args.bundled else "mixed_zenoh"] = r = mixed_zenoh(args.bundled)
        print(json.dumps(r, indent=1))
        out.write_text(json.dumps(results, indent=1) + "\n")
        return
    t0 = time.perf_counter()
    plan = bundled_plan()
    longest = max(plan.vehicles, key=lambda v: len(v.waypoints))
    items = plan_mission(plan, longest)
    results = {"mission": {"vehicle": longest.name, "items": len(items), "vehicles": len(plan.vehicles)},
               "upload": upload_times(items), "lost": lost_latency(), "schedule": schedule_keeping(plan),
               "mixed_in_process": mixed_in_process(plan), "mixed_zenoh": mixed_zenoh()}
    results["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(results, indent=1))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
