"""Benchmark: the cost of the road from the simulator's sensor columns to the on-board filter.

    python tests/bench/bench_readings.py [--minutes M] [--repeats R]

Issue 6 (dry-run speed, results byte-identical). One vehicle flies `sim_stub.World.single`
with three bottom transponders pinging every 2 s (what an agent of the dry run receives: the
20 Hz gyro, the 4 Hz compass, attitude, depth and speed, the replies); every tick's blocks
(`World._take`) are kept, then fed to a fresh filter two ways, alternately, R times each:
- rows: `readings_from` (one SensorReading and dict per row), then `OnboardFilter.process`
  on each (the route every non-simulator driver takes);
- columns: `OnboardFilter.process_columns` on the blocks (the agent's route with a
  `SimDriver`).
Both must end in the same state bit for bit (checked); the figures are CPU µs per tick and
per reading (medians) and their ratio. Writes tests/bench/results/readings.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.nav.onboard import OnboardConfig, OnboardFilter  # noqa: E402
from fleetplan.vehicle_io import Actuators  # noqa: E402
from sim_stub.config import load_sim_config  # noqa: E402
from sim_stub.world import World, readings_from  # noqa: E402

BEACONS = [{"id": "A", "north_m": 150.0, "east_m": -50.0, "depth_m": 20.0},
           {"id": "B", "north_m": -100.0, "east_m": 200.0, "depth_m": 18.0},
           {"id": "C", "north_m": 300.0, "east_m": 250.0, "depth_m": 22.0}]


def record(minutes: float) -> tuple[list, OnboardConfig, object]:
    config = load_sim_config(None, {"ranging": {"interval_s": 2.0, "beacons": BEACONS}})
    world = World.single(config=config, seed=1, heading_deg=30.0, speed_mps=1.5)
    driver = world.drivers()["auv1"]
    ticks = []
    for k in range(int(minutes * 240)):
        # a lazy figure of eight: straight, then turning one way and the other
        rudder = 0.0 if (k // 480) % 3 == 0 else (0.06 if (k // 480) % 3 == 1 else -0.06)
        driver.command(Actuators(rpm=1200.0, rudder_rad=rudder))
        world.step(0.25)
        ticks.append(world._take(0))
    cfg = OnboardConfig(declination_deg=world.declination_deg, sound_speed_mps=world.c_assumed)
    return ticks, cfg, world.origin


def by_rows(ticks, cfg, origin) -> tuple[float, OnboardFilter]:
    f = OnboardFilter(cfg, origin=origin)
    c0 = time.process_time()
    for blocks in ticks:
        for reading in readings_from(blocks):
            f.process(reading)
    return time.process_time() - c0, f


def by_columns(ticks, cfg, origin) -> tuple[float, OnboardFilter]:
    f = OnboardFilter(cfg, origin=origin)
    c0 = time.process_time()
    for blocks in ticks:
        f.process_columns(blocks)
    return time.process_time() - c0, f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    ticks, cfg, origin = record(args.minutes)
    n_read = sum(len(b[2][0]) for blocks in ticks for b in blocks)
    rows_s, cols_s = [], []
    for _ in range(args.repeats):
        a, fa = by_rows(ticks, cfg, origin)
        b, fb = by_columns(ticks, cfg, origin)
        rows_s.append(a)
        cols_s.append(b)
        same = (fa.state.x.tobytes() == fb.state.x.tobytes() and fa.state.P.tobytes() == fb.state.P.tobytes()
                and fa.stats == fb.stats)
        if not same:
            raise SystemExit("the two routes ended in different states")
    r, c = statistics.median(rows_s), statistics.median(cols_s)
    out = {"ticks": len(ticks), "readings": n_read, "repeats": args.repeats,
           "rows_us_per_tick": round(1e6 * r / len(ticks), 1),
           "columns_us_per_tick": round(1e6 * c / len(ticks), 1),
           "rows_us_per_reading": round(1e6 * r / n_read, 2),
           "columns_us_per_reading": round(1e6 * c / n_read, 2),
           "speedup": round(r / c, 2), "identical": True}
    for k, v in out.items():
        print(f"{k:>24}: {v}")
    res = ROOT / "tests" / "bench" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "readings.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
