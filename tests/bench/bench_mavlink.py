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

Run: python tests/bench/bench_mavlink.py   (writes tests/bench/results/mavlink.json)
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


def main() -> None:
    t0 = time.perf_counter()
    plan = bundled_plan()
    longest = max(plan.vehicles, key=lambda v: len(v.waypoints))
    items = plan_mission(plan, longest)
    results = {"mission": {"vehicle": longest.name, "items": len(items), "vehicles": len(plan.vehicles)},
               "upload": upload_times(items), "lost": lost_latency(), "schedule": schedule_keeping(plan),
               "mixed_in_process": mixed_in_process(plan)}
    results["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(results, indent=1))
    out = ROOT / "tests" / "bench" / "results" / "mavlink.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
