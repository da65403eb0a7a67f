"""Benchmark: wall time of `write_exports` (every format) for the bundled mission's size
(7 vehicles, 4 passes) and the large one (50 vehicles, 8 passes), per format; and how well the
MOOS export keeps the plan's timing when flown open loop by the project's helm (behaviors/) on a
kinematic AUV (8 m turn radius): the error of each measure leg's start time.

Run: python tests/bench/bench_exports.py   (writes tests/bench/results/exports.json)
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.exports import geojson, moos, picture, qgc, schedule, wpl  # noqa: E402
from tests.plan_fixtures import scaled_plan  # noqa: E402

FORMATS = {"moos": moos.write, "qgc": qgc.write, "wpl": wpl.write, "schedule": schedule.write,
           "geojson": geojson.write, "picture": picture.write}


def run(n_vehicles: int, n_passes: int, repeats: int = 3, plan=None) -> dict:
    plan = plan or scaled_plan(n_vehicles, n_passes)
    out = {"vehicles": len(plan.vehicles), "passes": len(plan.passes),
           "waypoints": sum(len(v.waypoints) for v in plan.vehicles), "grid_points": len(plan.grid)}
    total = 0.0
    with tempfile.TemporaryDirectory() as d:
        for name, fn in FORMATS.items():
            best = min(_time(fn, plan, Path(d)) for _ in range(repeats))
            out[f"{name}_s"] = round(best, 4)
            total += best
        out["total_s"] = round(total, 4)
        out["bytes"] = sum(p.stat().st_size for p in Path(d).iterdir())
    return out


def _time(fn, plan, d: Path) -> float:
    t0 = time.perf_counter()
    fn(plan, None, d)
    return time.perf_counter() - t0


def bundled_plan():
    """The bundled mission as the planner makes it (closed-form timing, as `--no-optimise`)."""
    from fleetplan.planner import make_plan
    from fleetplan.spec import load_spec
    from fleetplan.tracks import read_track

    spec = load_spec(ROOT / "missions" / "bundled" / "survey.toml")
    track = read_track(ROOT / "missions" / "bundled" / "ship_track.csv")
    return make_plan(track, spec, optimise=False), spec


def moos_timing(turn_radius_m: float = 8.0) -> dict:
    import math

    import numpy as np

    from behaviors.bhv import load_helm, parse_bhv
    from behaviors.objective import Domain
    from fleetplan.exports.legs import leg_groups

    plan, spec = bundled_plan()
    turn_radius_m = float(spec.fleet.turn_radius_m)
    errors = []
    for v in plan.vehicles:
        helm = load_helm(parse_bhv(moos.bhv_text(plan, v, lead_m=turn_radius_m)),
                         domain=Domain(max_speed_mps=2.5, speed_step_mps=0.01, max_depth_m=30.0,
                                       depth_step_m=0.5))
        groups = {g.number: g for g in leg_groups(v)}
        x0, y0 = moos.moos_xy([v.waypoints[0].lat], [v.waypoints[0].lon], plan.origin)
        x, y, hdg, dep, spd = float(x0[0]), float(y0[0]), 0.0, 0.0, 0.0
        dt, t, last = 0.25, v.waypoints[0].t, None
        helm.step(t)
        helm.post("DEPLOY", "true")
        while t < v.waypoints[-1].t + 600 and helm.bb.get("MISSION") != "complete":
            helm.bb.set_nav(x, y, hdg, spd, dep)
            dec = helm.step(t)
            leg = int(helm.bb.num("LEG", 0))
            if leg != last and leg in groups and groups[leg].kind == "measure":
                errors.append(t - groups[leg].t_start)
            last = leg
            if dec.ok:
                err = (dec.heading_deg - hdg + 180) % 360 - 180
                rate = math.degrees(spd / turn_radius_m) if spd > 0 else 10.0
                hdg = (hdg + max(-rate * dt, min(rate * dt, err))) % 360
                spd = dec.speed_mps
                x += spd * dt * math.sin(math.radians(hdg))
                y += spd * dt * math.cos(math.radians(hdg))
                if dec.depth_m is not None:
                    dep += max(-0.25 * dt, min(0.25 * dt, dec.depth_m - dep))
            t += dt
    e = np.array(errors)
    return {"plan": "missions/bundled (closed-form timing)", "vehicles": len(plan.vehicles),
            "passes": len(plan.passes), "turn_radius_m": turn_radius_m, "measure_legs": int(len(e)),
            "start_error_s": {"mean": round(float(e.mean()), 2), "min": round(float(e.min()), 2),
                              "max": round(float(e.max()), 2),
                              "p95_abs": round(float(np.percentile(np.abs(e), 95)), 2)}}


def main() -> None:
    results = {"synthetic_7x4": run(7, 4), "synthetic_50x8": run(50, 8, repeats=1)}
    try:
        results["bundled_mission"] = run(0, 0, plan=bundled_plan()[0])
    except ImportError as exc:
        print(f"bundled mission skipped: planner unavailable ({exc})")
    try:
        results["moos_open_loop_timing_bundled"] = moos_timing()
        m = results["moos_open_loop_timing_bundled"]
        print(f"MOOS export flown open loop by behaviors/ helm: {m['measure_legs']} measure legs, "
              f"start error mean {m['start_error_s']['mean']:+.2f} s, range "
              f"[{m['start_error_s']['min']:+.2f}, {m['start_error_s']['max']:+.2f}] s, "
              f"|p95| {m['start_error_s']['p95_abs']:.2f} s")
    except ImportError as exc:
        print(f"MOOS timing skipped: behaviors helm or planner unavailable ({exc})")
    for k, r in results.items():
        if "waypoints" not in r:
            continue
        print(f"{k}: {r['vehicles']} vehicles, {r['passes']} passes, {r['waypoints']} waypoints, "
              f"{r['grid_points']} grid points -> total {r['total_s']:.3f} s "
              + " ".join(f"{f}={r[f + '_s']:.3f}" for f in FORMATS))
    path = ROOT / "tests" / "bench" / "results" / "exports.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
