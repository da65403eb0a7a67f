"""Benchmark: seven vehicles, one simulated hour, every sensor (magnetometer at 50 Hz included),
ranging to the ship's transponders every 2 s, the ship passing over the formation again and
again; constant actuators, no agents. Target: >= 1000x faster than real time. The hour is run
three times and the best is reported (wall and CPU time, with the load average: the machine is
shared). Also: the world stepped at 0.25 s with every driver read (as a dry run drives it), and
the paper's magnetometer figures (sec. V) side by side.

    python tests/bench/bench_sim.py            # writes tests/bench/results/sim.json
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.geodesy import Origin  # noqa: E402
from fleetplan.track import LocalTrack  # noqa: E402
from fleetplan.vehicle_io import Actuators  # noqa: E402
from sim_stub.ship import Ship  # noqa: E402
from sim_stub.world import World  # noqa: E402

SIM_S = 3600.0
N_VEHICLES = 7


def shuttle_track(t_end: float) -> LocalTrack:
    """A ship going back and forth over the formation on a 600 m line at 3 m/s."""
    leg_s = 200.0
    t = np.arange(0.0, t_end + leg_s, leg_s)
    north = np.where(np.arange(len(t)) % 2 == 0, -300.0, 300.0)
    heading = np.where(np.arange(len(t)) % 2 == 0, 180.0, 0.0)
    heading = np.roll(heading, -1)    # heading on the leg that starts at each point
    return LocalTrack(t=t, north=north, east=np.full(len(t), 9.0), heading_deg=heading)


def build(seed: int = 1) -> World:
    ship = Ship(shuttle_track(SIM_S), ({"id": "T1", "x": 20.0, "y": 0.0, "z": 2.0},
                                      {"id": "T2", "x": -20.0, "y": 0.0, "z": 2.0}))
    w = World(epoch=datetime(2009, 10, 1, 17, tzinfo=timezone.utc), origin=Origin(47.98, -116.56),
              names=[f"auv{i + 1}" for i in range(N_VEHICLES)], seed=seed, ship=ship)
    for i, name in enumerate(w.names):
        w.place(name, -900.0, 3.0 * i, 10.0, 0.0, 1.5)
    for d in w.drivers().values():
        # a slow turn keeps headings, hence the magnetic signature, changing
        d.command(Actuators(rpm=1500.0, rudder_rad=0.003, elevator_rad=-0.01))
    return w


def paper_checks() -> dict:
    """The paper's magnetometer figures (sec. V) against the simulated sensor, same runs as the tests."""
    from sim_stub.config import load_sim_config
    from tests.test_sim_paper import CALM, PaperController, fly, total_field

    stds, mins, h_mins, means = [], [], [], []
    for seed in range(1, 9):          # eight vehicles: each draws its own hard/soft iron and errors
        w = World.single(config=load_sim_config(overrides=CALM), seed=seed, heading_deg=130.0, speed_mps=1.5)
        fly(w, lambda t: (1.0, 130.0, 1500.0, None if t < 40.0 else -0.35), 130.0)
        t, b = total_field(w)
        straight = (t > 10) & (t < 40)
        ref = b[straight].mean()
        c = t > 50
        tr = w.stream("auv1", "truth")
        h = np.degrees(np.interp(t[c][np.argmin(b[c])], tr["t"], np.unwrap(np.radians(tr["heading_deg"])))) % 360
        stds.append(float(b[straight].std()))
        mins.append(float(b[c].min() - ref))
        h_mins.append(float((h + 180) % 360 - 180))
        means.append(float(ref))

    cfg = load_sim_config(overrides={**CALM, "pilings": [{"north_m": 1.5, "east_m": 60.0}]})
    p = World.single(config=cfg, seed=5, heading_deg=90.0, speed_mps=1.5, depth_m=1.0)
    drv, ctl = p.drivers()["auv1"], PaperController(p.declination_deg)
    while p.t < 80.0:
        ctl.update(drv.read())
        x = p.truth("auv1")
        rudder = np.radians(((90.0 - x["heading_deg"]) + 180) % 360 - 180) + 0.3 * x["north_m"]
        drv.command(ctl.command(1.0, 90.0, 1500.0, 0.25, rudder=rudder))
        p.step(0.25)
    tp, bp = total_field(p)
    ptr = p.stream("auv1", "truth")
    comp = p.stream("auv1", "compass")
    true_h = np.degrees(np.interp(comp["t"], ptr["t"], np.unwrap(np.radians(ptr["heading_deg"]))))
    dev = (comp["heading_deg"] + p.declination_deg - true_h + 180.0) % 360.0 - 180.0
    near = (comp["t"] > 25) & (comp["t"] < 55)
    return {
        "seeds": "1-8 (one vehicle each) for the straight run and circle; 5 for the piling",
        "straight_run_total_field_std_nT": {"sim_mean": round(np.mean(stds), 1),
                                            "sim_range": [round(min(stds), 1), round(max(stds), 1)], "paper": 21.0},
        "straight_run_total_field_mean_nT": {"sim": round(float(np.mean(means)), 0), "paper": 52995.0,
                                            "note": "IGRF-14 + site offset; the paper's site read 2,500 nT under IGRF"},
        "circle_largest_deviation_nT": {"sim_mean": round(float(np.mean(mins)), 0),
                                        "sim_range": [round(min(mins), 0), round(max(mins), 0)], "paper": -475.0},
        "circle_heading_at_largest_deviation_deg": {"sim": [round(h, 0) for h in h_mins], "paper": "near 0"},
        "piling_deflection_at_1p5m_nT": {"sim": round(float(np.abs(bp - np.median(bp[tp < 20])).max()), 0),
                                         "paper": 8000.0},
        "piling_compass_swing_deg": {"sim": [round(float(dev[near].min() - np.median(dev[comp["t"] < 20])), 1),
                                             round(float(dev[near].max() - np.median(dev[comp["t"] < 20])), 1)],
                                     "paper": "+-10"},
    }


def main() -> None:
    # best of three: the machine is shared, and a benchmark measures us, not the neighbours
    walls, cpus = [], []
    for _ in range(3):
        w = build()
        t0, c0 = time.perf_counter(), time.process_time()
        w.run_until(SIM_S)
        w.flush()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    wall, cpu = min(walls), min(cpus)
    samples = {s: sum(len(w.stream(n, s).get("t", ())) for n in w.names)
               for s in ("compass", "attitude", "depth", "speed", "imu", "mag", "ranges", "truth")}
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        w.write_run(tmp)
        write_s = time.perf_counter() - t1
    result = {"vehicles": N_VEHICLES, "sim_s": SIM_S, "wall_s": round(wall, 3),
              "real_time_ratio": round(SIM_S / wall, 1), "target_ratio": 1000.0,
              "cpu_s": round(cpu, 3), "cpu_time_ratio": round(SIM_S / cpu, 1),
              "wall_s_runs": [round(x, 3) for x in walls],
              "load_average_1min": round(os.getloadavg()[0], 2),
              "write_run_s": round(write_s, 2), "samples": samples, "dt_s": w.dt,
              "cpu_count": os.cpu_count()}
    # as a dry run drives it: step 0.25 s, every driver read at each step (world cost only)
    w2 = build(seed=2)
    drivers = w2.drivers()
    t0 = time.perf_counter()
    while w2.t < 300.0:
        w2.step(0.25)
        for d in drivers.values():
            d.read()
    result["stepped_4hz_with_reads_ratio"] = round(300.0 / (time.perf_counter() - t0), 1)
    result["paper_checks"] = paper_checks()
    print(json.dumps(result, indent=1))
    out = ROOT / "tests" / "bench" / "results" / "sim.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
