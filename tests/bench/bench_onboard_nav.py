"""Benchmark: on-board navigation accuracy on the Bayview course, and the cost of a filter step.

    python tests/bench/bench_onboard_nav.py [--seeds N] [--no-sim]

Targets (issue 6): mean horizontal error <= 1.0 m with ranges every 30 s (paper: 1.84 m) and
<= 0.5 m with ranges every 2 s, over several seeds (median and worst reported); one 4 Hz
predict + compass update under 30 µs.

Two sources of logs:
- synthetic (tests/navlog_synth.py): kinematic truth with every error source on (current,
  RPM scale, compass bias, sound speed, dropped replies, gyro bias), three laps of the course;
- sim_stub (when importable): the course flown closed loop in `sim_stub.World.single` by the
  paper's controllers (fleetplan.agent.controllers) steering on the on-board estimate, as the
  agent will; the simulator's own dynamics and sensor models, multipath included; once with
  its default settings and once harsher (HARSH: more outliers, 10 m/s sound-speed error, 20 %
  dropped replies, 0.18 m/s current, 8 % RPM scale, 2 deg compass bias).
The paper's 4-state filter (onboard.paper_config) runs on the same logs for comparison.
Writes tests/bench/results/onboard_nav.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.nav.onboard import (Controls, OnboardConfig, initial_state, paper_config,  # noqa: E402
                                   predict, run_onboard, update_compass)
from tests.navlog_synth import bayview, fly_sim, horizontal_error, make_log  # noqa: E402

TARGETS = {30.0: 1.0, 2.0: 0.5}
PAPER_M = {30.0: 1.84}


def summary(values):
    v = np.asarray(values, float)
    return {"median": float(np.median(v)), "worst": float(v.max()), "best": float(v.min()),
            "per_seed": [round(float(x), 4) for x in v]}


def step_cost_us(n: int = 20000) -> dict:
    """Best of 5 (the machine is shared); with a 9x9 F P F' matmul timed alongside, so the
    ratio says what the step costs in numpy calls whatever the load."""
    cfg = OnboardConfig()
    st = initial_state(0.0, 1.0, cfg, pos_sigma_m=1.0, has_gyro=True)
    u = Controls(1.5, 1.0, 0.01, True)
    F, P = np.eye(9), st.P
    best = ref = math.inf
    for _ in range(5):
        s = st
        t0 = time.perf_counter()
        for _ in range(n // 5):
            s = predict(s, 0.25, u, cfg)
            s, _ = update_compass(s, 1.0, 0.01, cfg)
        best = min(best, (time.perf_counter() - t0) / (n // 5) * 1e6)
        t0 = time.perf_counter()
        for _ in range(n // 5):
            F @ P @ F.T
        ref = min(ref, (time.perf_counter() - t0) / (n // 5) * 1e6)
    return {"predict_plus_compass_update_us": best, "fpft_9x9_us": ref,
            "step_in_fpft_units": best / ref, "target_us": 30.0}


def synthetic(seeds: int) -> dict:
    out = {}
    for interval in (30.0, 2.0):
        ours, paper, replay_us = [], [], []
        for seed in range(seeds):
            s = bayview(seed=seed, range_interval_s=interval)
            log = make_log(s)
            t0 = time.perf_counter()
            nav = run_onboard(log)
            replay_us.append((time.perf_counter() - t0) / len(nav["t"]) * 1e6)
            ours.append(horizontal_error(nav, log, s.surface_s).mean())
            paper.append(horizontal_error(run_onboard(log, paper_config()), log, s.surface_s).mean())
        out[f"ranges_every_{int(interval)}s"] = {
            "onboard_mean_error_m": summary(ours), "paper_4state_mean_error_m": summary(paper),
            "target_m": TARGETS[interval], "paper_reported_m": PAPER_M.get(interval),
            "replay_us_per_4hz_step": float(np.median(replay_us)),
            "met": bool(max(ours) <= TARGETS[interval])}
    return out


HARSH = {"ranging": {"outlier_probability": 0.1, "outlier_poor_geometry": 0.3,
                     "sound_speed_error_mps": 10.0, "drop_probability": 0.2},
         "water": {"current_ne_mps": [0.15, -0.1]}, "speed": {"scale_sigma": 0.08},
         "compass": {"bias_sigma_deg": 2.0}}


def simulated(seeds: int, sim_overrides: dict | None = None) -> dict:
    try:
        import sim_stub.world  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - report why, keep the synthetic figures
        return {"available": False, "reason": f"sim_stub not importable: {exc}"}
    out = {"available": True, "sim_overrides": sim_overrides or {}}
    for interval in (30.0, 2.0):
        live, replay, paper, rt = [], [], [], []
        stats = {}
        for seed in range(seeds):
            log, live_err, wall, sim_s = fly_sim(seed, interval, sim_overrides=sim_overrides)
            live.append(live_err.mean())
            nav = run_onboard(log)
            replay.append(horizontal_error(nav, log, 20.0).mean())
            paper.append(horizontal_error(run_onboard(log, paper_config()), log, 20.0).mean())
            rt.append(sim_s / wall)
            for k, v in nav["_stats"].items():
                stats[k] = stats.get(k, 0) + v
        out[f"ranges_every_{int(interval)}s"] = {
            "onboard_in_loop_mean_error_m": summary(live),
            "onboard_replay_mean_error_m": summary(replay),
            "paper_4state_replay_mean_error_m": summary(paper),
            "target_m": TARGETS[interval], "paper_reported_m": PAPER_M.get(interval),
            "closed_loop_x_real_time": float(np.median(rt)), "filter_events": stats,
            "met": bool(max(live) <= TARGETS[interval])}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--no-sim", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    result = {"benchmark": "onboard_nav", "course": "missions/bayview/course.toml (3 laps)",
              "seeds": args.seeds, "speed": step_cost_us(), "synthetic": synthetic(args.seeds)}
    if not args.no_sim:
        result["sim_stub"] = simulated(args.seeds)
        result["sim_stub_harsh"] = simulated(args.seeds, HARSH)
    result["wall_s"] = time.perf_counter() - t0
    print(json.dumps(result, indent=1))
    out = ROOT / "tests" / "bench" / "results" / "onboard_nav.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
