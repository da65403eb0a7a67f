"""Post-processing benchmark: navigation error, calibration, signature accuracy, speed.

Run: python tests/bench/bench_post.py [--quick] [--dryrun RUN_DIR ...]. Prints the figures and writes them to
tests/bench/results/post.json. Data: tests/postdata_synth.py (independent of sim_stub);
the Bayview course from missions/bayview/course.toml.
"""

from __future__ import annotations

import io
import json
import math
import resource
import sys
import os
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan import lowpass, magcal  # noqa: E402
from fleetplan.commands.process import process  # noqa: E402
from fleetplan.csvio import read_csv  # noqa: E402
from fleetplan.nav.post import smooth  # noqa: E402
from tests.postdata_synth import (ShipModel, ambient_drift_nT, earth_field, fly, make_run,  # noqa: E402
                                  sensor_log, survey_vehicle, true_anomaly)


def nav_error(log, path):
    res = smooth(log)
    c = res.columns
    err = np.hypot(c["north_m"] - np.interp(c["t"], path.t, path.north), c["east_m"] - np.interp(c["t"], path.t, path.east))
    return float(err.mean()), float(np.percentile(err, 95)), res


def bayview(seed):
    doc = tomllib.loads((ROOT / "missions" / "bayview" / "course.toml").read_text())
    v = doc["vehicle"]
    p = np.array(v["start"], float)
    wps = []
    for leg in doc["legs"]:
        h = math.radians(leg["heading_deg"])
        p = p + leg["length_m"] * np.array([math.cos(h), math.sin(h)])
        wps.append(tuple(p))
    tp = doc["transponders"]
    beacons = {"beacon": np.array([t["id"] for t in tp], dtype=object), "t": np.zeros(len(tp)),
               "north_m": np.array([t["north_m"] for t in tp], float), "east_m": np.array([t["east_m"] for t in tp], float),
               "depth_m": np.array([t["depth_m"] for t in tp], float)}
    start = np.array(v["start"], float) - 20.0 * np.array([math.cos(math.radians(135)), math.sin(math.radians(135))])
    path = fly(tuple(start), [tuple(v["start"])] + wps, speed=v["speed_mps"], depth_m=v["depth_m"],
               lookahead_m=v.get("lookahead_m", 8.0), seed=seed, current=(0.05, 0.03))
    return sensor_log("auv1", path, seed=seed, beacons=beacons), path


def dryrun_figures(run: Path) -> dict:
    """Nav and signature errors of `fleetplan process` on a dry run, against sim_stub's truth."""
    from fleetplan.plan import read_plan
    from sim_stub.world import World

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        c0 = time.perf_counter()
        process(run, out, jobs=2, stream=io.StringIO())
        wall = time.perf_counter() - c0
        plan = read_plan(run / "plan.json")
        seed = json.loads((run / "summary.json").read_text()).get("seed", 0)
        world = World.from_plan(plan, seed=seed)
        earth = world.earth.at(np.array([0.0]))[0]
        sig = read_csv(out / "signature.csv", required=("pass", "heading_deg", "x", "y", "depth", "b_anomaly_nT"))
        passes = []
        for p in sorted(set(sig["pass"])):
            s = sig["pass"] == p
            h = np.radians(sig["heading_deg"][s][0])
            x, y, d = sig["x"][s], sig["y"][s], sig["depth"][s]
            pts = np.column_stack([x * np.cos(h) - y * np.sin(h), x * np.sin(h) + y * np.cos(h), d])
            m = len(x)
            b = world.ship_magnet.field_nt(pts, np.zeros((m, 2)), np.full(m, h), np.repeat(earth[None], m, 0))
            tru = np.linalg.norm(earth + b, axis=1) - np.linalg.norm(earth)
            rms = float(np.sqrt(np.mean((sig["b_anomaly_nT"][s] - tru) ** 2)))
            passes.append({"pass": int(p), "rms_pct": 100 * rms / float(np.abs(tru).max()), "points": int(m)})
        nav = []
        for vdir in sorted((run / "vehicles").iterdir()):
            nv = read_csv(out / "nav" / f"{vdir.name}.csv", required=("t", "north_m", "east_m"))
            tr = read_csv(vdir / "truth.csv", required=("t", "north_m", "east_m"))
            e = np.hypot(nv["north_m"] - np.interp(nv["t"], tr["t"], tr["north_m"]),
                         nv["east_m"] - np.interp(nv["t"], tr["t"], tr["east_m"]))
            nav.append(float(e.mean()))
        report = json.loads((out / "report.json").read_text())
    fig = {"run": str(run), "post_nav_mean_m": float(np.mean(nav)), "post_nav_worst_vehicle_m": float(np.max(nav)),
           "signature_rms_pct_mean": float(np.mean([p["rms_pct"] for p in passes])),
           "signature_rms_pct_worst": float(np.max([p["rms_pct"] for p in passes])), "passes": passes,
           "coverage": report["coverage"], "process_wall_s": wall}
    print(f"dry run {run}: post nav mean {fig['post_nav_mean_m']:.3f} m (worst vehicle {fig['post_nav_worst_vehicle_m']:.3f}); "
          f"signature RMS {fig['signature_rms_pct_mean']:.2f}% of peak (worst pass {fig['signature_rms_pct_worst']:.2f}%); "
          f"coverage {fig['coverage']:.3f}; processed in {wall:.1f} s")
    return fig


def main(quick=False, dryruns=()):
    seeds = range(3) if quick else range(5)
    out: dict = {"paper": {"post_nav_mean_m": 0.74, "straight_std_nT": 21.0, "uncalibrated_swing_nT": -475.0}}
    # 1. navigation, ranges every 2 s
    rows = []
    for s in seeds:
        m1, p1, r1 = nav_error(*survey_vehicle(seed=s, duration_legs=3))
        m2, p2, _ = nav_error(*bayview(s))
        rows.append({"seed": s, "survey_mean_m": m1, "survey_p95_m": p1, "bayview_mean_m": m2, "bayview_p95_m": p2,
                     "sound_speed_mps": r1.report["estimates"]["sound_speed_mps"]})
        print(f"nav seed {s}: survey mean {m1:.3f} m (p95 {p1:.3f}), Bayview course mean {m2:.3f} m (p95 {p2:.3f})")
    out["nav"] = {"seeds": rows, "survey_mean_m": float(np.mean([r["survey_mean_m"] for r in rows])),
                  "bayview_mean_m": float(np.mean([r["bayview_mean_m"] for r in rows])), "target_m": 0.3}
    # 2. calibration
    cal_rows = []
    for s in seeds:
        log, path = survey_vehicle(seed=s, duration_legs=3, circle_s=80.0)
        tr = np.arange(0.0, path.t[-1] + 1.0, 1.0)
        ref = (tr, np.linalg.norm(earth_field()) + ambient_drift_nT(tr))
        cal = magcal.calibrate_log(log, reference=ref)
        m = log.streams["mag"]
        raw = np.column_stack([m["bx_nT"], m["by_nT"], m["bz_nT"]])
        tot = np.linalg.norm(cal.apply(lowpass.lowpass(m["t"], raw)), axis=1)
        truth = np.linalg.norm(earth_field()) + ambient_drift_nT(m["t"])
        rate = np.abs(np.gradient(np.unwrap(path.heading), path.t))
        straight = (np.interp(m["t"], path.t, rate) < math.radians(0.5)) & (m["t"] > cal.t_span[1] + 5)
        # as the paper measured it: the std of the total field on a straight, level run
        std = float(np.std(tot[straight] - truth[straight]))
        raw_std = float(np.std(np.linalg.norm(lowpass.lowpass(m["t"], raw), axis=1)[straight]))
        cal_rows.append({"seed": s, "straight_std_nT": std, "raw_straight_std_nT": raw_std, "swing_nT": cal.swing_nT,
                         "raw_swing_nT": cal.raw_swing_nT, "residual_nT": cal.residual_nT})
        print(f"calibration seed {s}: straight-run std {std:.1f} nT (raw {raw_std:.0f}), heading swing "
              f"{cal.swing_nT:.1f} nT (raw {cal.raw_swing_nT:.0f}), residual {cal.residual_nT:.1f} nT")
    out["calibration"] = {"seeds": cal_rows, "straight_std_nT": float(np.mean([r["straight_std_nT"] for r in cal_rows])),
                          "swing_nT_max": float(np.max([r["swing_nT"] for r in cal_rows])), "target_nT": 25.0}
    # 3. signature + 4. speed: a 7-vehicle run with four headings
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        headings = (0.0, 180.0, 90.0, 270.0) * (1 if quick else 3)
        t0 = time.perf_counter()
        make_run(tmp / "run", vehicles=7, headings=headings, seed=11)
        t_make = time.perf_counter() - t0
        plan = json.loads((tmp / "run" / "plan.json").read_text())
        duration = plan["summary"]["duration_s"]
        def cpu():
            a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
            return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
        c0 = cpu()
        t0 = time.perf_counter()
        process(tmp / "run", tmp / "out", jobs=2, stream=io.StringIO())
        wall = time.perf_counter() - t0
        cpu_s = cpu() - c0
        load = os.getloadavg()[0]
        sig = read_csv(tmp / "out" / "signature.csv",
                       required=("pass", "heading_deg", "x", "y", "depth", "b_anomaly_nT", "b_anomaly_local_nT"))
        ship = ShipModel()
        per_pass = []
        for p in sorted(set(sig["pass"])):
            s = sig["pass"] == p
            tru = true_anomaly(ship, sig["heading_deg"][s][0], np.column_stack([sig["x"][s], sig["y"][s], sig["depth"][s]]))
            peak = float(np.abs(tru).max())
            rms = float(np.sqrt(np.mean((sig["b_anomaly_nT"][s] - tru) ** 2)))
            rms_local = float(np.sqrt(np.mean((sig["b_anomaly_local_nT"][s] - tru) ** 2)))
            per_pass.append({"pass": int(p), "heading_deg": float(sig["heading_deg"][s][0]), "peak_nT": peak,
                             "rms_nT": rms, "rms_pct": 100 * rms / peak, "rms_local_pct": 100 * rms_local / peak})
        report = json.loads((tmp / "out" / "report.json").read_text())
    worst = max(r["rms_pct"] for r in per_pass)
    print(f"signature: RMS error {np.mean([r['rms_pct'] for r in per_pass]):.2f}% of peak (worst pass {worst:.2f}%; "
          f"plain local averaging {np.mean([r['rms_local_pct'] for r in per_pass]):.2f}%), coverage {report['coverage']:.3f}")
    print(f"speed: 7 vehicles, {duration / 60:.0f} min of logs processed in {wall:.1f} s wall on 2 workers, "
          f"{cpu_s:.1f} s CPU (load average {load:.1f} on {os.cpu_count()} cores; logs written in {t_make:.1f} s)")
    out["signature"] = {"passes": per_pass, "rms_pct_mean": float(np.mean([r["rms_pct"] for r in per_pass])),
                        "rms_pct_worst": worst, "coverage": report["coverage"], "target_pct": 2.0}
    out["speed"] = {"vehicles": 7, "duration_s": duration, "process_wall_s": wall, "process_cpu_s": cpu_s,
                    "load_average": load, "jobs": 2, "target_s": 60.0,
                    "wall_if_idle_s": cpu_s / 2}
    if dryruns:
        out["dryrun"] = [dryrun_figures(Path(d)) for d in dryruns]
    res = ROOT / "tests" / "bench" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "post.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {res / 'post.json'}")


if __name__ == "__main__":
    # --dryrun RUN_DIR (repeatable): also evaluate `fleetplan dryrun` output against sim_stub's truth
    args = sys.argv[1:]
    runs = [args[i + 1] for i, a in enumerate(args) if a == "--dryrun" and i + 1 < len(args)]
    main(quick="--quick" in args, dryruns=runs)
