"""Benchmark: one helm iteration with five active behaviours.

Waypoint, ConstantDepth, MaxDepth, OpRegion and AvoidCollision against six contacts on
collision-ish courses, the vehicle flown by a kinematic model so every iteration is a real one.
Target (issue 4): under 0.5 ms per iteration, so seven vehicles at 10 Hz cost under 4 % of a
core.  Run:  python tests/bench/bench_helm.py   (writes tests/bench/results/helm.json)
"""

from __future__ import annotations

import json
import os
import math
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from behaviors.avoid import AvoidCollision  # noqa: E402
from behaviors.depth import ConstantDepth, MaxDepth  # noqa: E402
from behaviors.helm import Helm  # noqa: E402
from behaviors.objective import Domain  # noqa: E402
from behaviors.opregion import OpRegion  # noqa: E402
from behaviors.waypoint import Waypoint  # noqa: E402


def build() -> Helm:
    helm = Helm([
        Waypoint(name="survey", points=[(0, 200), (200, 200), (200, 0), (0, 0)], speed=1.5,
                 lead=10, lead_damper=2, capture_radius=5, slip_radius=15, repeat="forever"),
        ConstantDepth(name="depth", depth=10, duration="no-time-limit"),
        MaxDepth(name="maxdepth", max_depth=30, pwt=200),
        OpRegion(name="opregion", polygon=[(-500, -500), (700, -500), (700, 700), (-500, 700)],
                 max_depth=50),
        AvoidCollision(name="avoid", pwt=300, pwt_outer_dist=400, pwt_inner_dist=100,
                       completed_dist=1000, min_util_cpa_dist=10, max_util_cpa_dist=40),
    ], domain=Domain(max_speed_mps=2.5, max_depth_m=100.0, optional=frozenset()))
    return helm


def run_once(n_warm: int, n: int) -> tuple[list[float], float]:
    helm = build()
    bb = helm.bb
    x, y, h, v, d = -20.0, -20.0, 45.0, 1.0, 5.0
    dt = 0.1
    contacts = [(100 + 30 * k, 150 - 40 * k, (200 + 37 * k) % 360, 1.0 + 0.1 * k) for k in range(6)]
    samples, cpu_samples = [], []
    states_active = 0
    for i in range(n_warm + n):
        t = i * dt
        bb.set_nav(x, y, h, v, d)
        for k, (cx, cy, ch, cs) in enumerate(contacts):
            # contacts orbit slowly about their start so they stay within range of the vehicle
            a = math.radians(ch + 2.0 * t)
            bb.set_contact(f"c{k}", x + 0.5 * (cx - x) + 60 * math.sin(a), y + 0.5 * (cy - y) + 60 * math.cos(a),
                           (ch + 2.0 * t) % 360, cs, 0.0, t)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        dec = helm.step(t)
        el = time.perf_counter() - t0
        cpu = time.thread_time() - c0
        if i >= n_warm:
            samples.append(el)
            cpu_samples.append(cpu)
            states_active += sum(1 for s in dec.states.values() if s == "active")
        if dec.ok:
            dh = (dec.heading_deg - h + 180) % 360 - 180
            h = (h + max(-10 * dt, min(10 * dt, dh))) % 360
            v += max(-0.2 * dt, min(0.2 * dt, dec.speed_mps - v))
            d += max(-0.3 * dt, min(0.3 * dt, dec.depth_m - d))
        x += v * dt * math.sin(math.radians(h))
        y += v * dt * math.cos(math.radians(h))
    return samples, cpu_samples, states_active / n


def main() -> int:
    rounds, n = 3, 3000
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    per_round, samples, cpu, active = [], [], [], 0.0
    for _ in range(rounds):
        s, c, a = run_once(200, n)
        per_round.append(statistics.fmean(s) * 1e3)
        samples += s
        cpu += c
        active += a / rounds
    cpu_ms = sorted(c * 1e3 for c in cpu)
    cpu_mean = statistics.fmean(cpu_ms)
    cpu_p95 = cpu_ms[int(0.95 * len(cpu_ms))]
    ms = sorted(s * 1e3 for s in samples)
    mean = statistics.fmean(ms)
    median = ms[len(ms) // 2]
    p95 = ms[int(0.95 * len(ms))]
    p99 = ms[int(0.99 * len(ms))]
    fleet_pct = cpu_mean / 1e3 * 7 * 10 * 100
    res = {
        "what": "one helm iteration: waypoint, constant depth, max depth, op region, "
                "collision avoidance vs 6 contacts",
        "iterations": n * rounds,
        "rounds": rounds,
        "mean_ms": round(mean, 4),
        "median_ms": round(median, 4),
        "round_mean_ms": [round(r, 4) for r in per_round],
        "load_average_1min_at_start": load,
        "p95_ms": round(p95, 4),
        "p99_ms": round(p99, 4),
        "cpu_mean_ms": round(cpu_mean, 4),
        "cpu_p95_ms": round(cpu_p95, 4),
        "target_ms": 0.5,
        "mean_behaviours_producing_objectives": round(active, 2),
        "seven_vehicles_10hz_core_pct": round(fleet_pct, 2),
        "target_core_pct": 4.0,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "pass": bool(cpu_mean < 0.5 and fleet_pct < 4.0),
    }
    print(f"helm iteration (5 behaviours, 6 contacts): mean {mean:.3f} ms  p95 {p95:.3f} ms  "
          f"p99 {p99:.3f} ms  (target < 0.5 ms)")
    print(f"helm iteration CPU time (this thread only, immune to other load): mean {cpu_mean:.3f} ms  "
          f"p95 {cpu_p95:.3f} ms")
    print(f"per-round means (ms): {', '.join(f'{r:.3f}' for r in per_round)}; median {median:.3f} ms; "
          f"load average at start {load}")
    print(f"behaviours producing objectives per iteration: {active:.2f} (OpRegion runs but, as in MOOS, "
          f"produces none)")
    print(f"7 vehicles x 10 Hz: {fleet_pct:.2f} % of one core by CPU time (target < 4 %)")
    out = ROOT / "tests" / "bench" / "results" / "helm.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
