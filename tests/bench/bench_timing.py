"""Timing optimiser: energy saved, survey shortened, solve times (issue 3 targets).

    python tests/bench/bench_timing.py [--skip-large]

* energy - the bundled mission, optimised vs the closed-form plan with the same measurement
  legs; with the floor no timing can beat (fixed legs as planned, every fixed-time gap at the
  minimum speed, launch and recovery straight at the best-range speed) to show what is left;
* survey time - the bundled ranging pattern as an untimed GPX route sailed at 2.5 m/s, ship
  speeds free in [1.5, 4.0] m/s between passes;
* solve time on this machine - bundled 7 x 4 (target < 2 s), 50 vehicles x 8 passes
  (target < 60 s), a warm re-timing of the remaining legs (target < 200 ms).

Writes tests/bench/results/timing.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "bench"))

import numpy as np  # noqa: E402

from fleetplan import validate as checks  # noqa: E402
from fleetplan.geodesy import ned_to_geodetic  # noqa: E402
from fleetplan.planner import make_plan  # noqa: E402
from fleetplan.spec import load_spec  # noqa: E402
from fleetplan.timing import optimise, retime  # noqa: E402
from fleetplan.timing.energy import best_range_speed_mps, plan_energy_j, power_w  # noqa: E402
from fleetplan.timing.gaps import plan_layouts  # noqa: E402
from fleetplan.timing.zones import zones_ne  # noqa: E402
from fleetplan.tracks import read_track  # noqa: E402

BUNDLED = ROOT / "missions" / "bundled"


def _violations(plan, spec):
    area, keep = zones_ne(spec, plan.origin) or (None, [])
    return [str(v) for v in checks.validate(plan, spec, None, area=area, keep_out=keep)]


def energy_floor_j(plan, spec) -> dict:
    """What no re-timing of this plan can beat, and how the closed-form energy splits."""
    f = spec.fleet
    fixed = gaps_fixed_time = free = 0.0
    for lay in plan_layouts(plan):
        w = lay.vehicle.waypoints
        for b in lay.blocks:
            fixed += sum(power_w(a.speed, f) * (c.t - a.t) for a, c in zip(w[b.first:b.last], w[b.first + 1:b.last + 1]))
        for g in lay.gaps:
            if g.kind == "between":
                gaps_fixed_time += power_w(f.speed_mps[0], f) * g.duration_s
            else:
                d = float(np.hypot(g.end.north - g.start.north, g.end.east - g.start.east))
                v = best_range_speed_mps(f)
                free += power_w(v, f) * d / v
    hotel = sum(f.hotel_power_w * (v.waypoints[-1].t - v.waypoints[0].t) for v in plan.vehicles)
    return {"fixed_legs_j": fixed, "fixed_time_gaps_at_vmin_j": gaps_fixed_time,
            "launch_recovery_straight_at_best_range_j": free,
            "floor_total_j": fixed + gaps_fixed_time + free, "hotel_j_closed_form": hotel}


def bundled(repeats: int = 3) -> dict:
    spec = load_spec(BUNDLED / "survey.toml")
    track = read_track(BUNDLED / "ship_track.csv")
    closed = make_plan(track, spec, optimise=False)
    walls, opt = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        opt = optimise(closed, spec, track)
        walls.append(time.perf_counter() - t0)
    e0 = sum(plan_energy_j(closed, spec.fleet).values())
    e1 = sum(plan_energy_j(opt, spec.fleet).values())
    floor = energy_floor_j(closed, spec)
    t0 = time.perf_counter()
    shaped = optimise(closed, spec, track, reshape=True)
    shaped_s = time.perf_counter() - t0
    e2 = sum(plan_energy_j(shaped, spec.fleet).values())
    s = opt.summary["solver"]
    # warm re-timing: the ship 60 s late at its second gate, asked during pass 0
    p1 = opt.passes[1]
    t_now = opt.passes[0].t_gate + 20.0
    retime(opt, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + 60.0)
    rt = []
    for k in range(20):
        t0 = time.perf_counter()
        re = retime(opt, spec, t_now=t_now, pass_index=p1.index, t_gate_new=p1.t_gate + 30.0 + 3.0 * k)
        rt.append(time.perf_counter() - t0)
    return {
        "vehicles": len(opt.vehicles), "passes": len(opt.passes),
        "energy_closed_form_j": e0, "energy_optimised_j": e1, "energy_saving": 1.0 - e1 / e0,
        "energy_target_saving": 0.20,
        "energy_floor": floor, "saving_available_at_floor": 1.0 - floor["floor_total_j"] / e0,
        "reshape": {"energy_optimised_j": e2, "energy_saving": 1.0 - e2 / e0, "optimise_wall_s": shaped_s,
                    "reshaped": shaped.summary["solver"]["reshaped_round_zones"],
                    "violations": _violations(shaped, spec)},
        "optimise_wall_s": walls, "optimise_wall_s_best": min(walls), "target_s": 2.0,
        "ipopt_solve_s": s["solve_s"], "iterations": s["iterations"], "rounds": s["rounds"],
        "lazy_separation_constraints": s["lazy_separation_constraints"],
        "kept_as_planned": s["kept_as_planned"], "status": s["status"],
        "violations_closed_form": _violations(closed, spec), "violations_optimised": _violations(opt, spec),
        "retime_warm_s_median": statistics.median(rt), "retime_warm_s_max": max(rt), "retime_target_s": 0.2,
        "violations_retimed": _violations(re, spec),
    }


def _route_gpx(path: Path) -> None:
    """The bundled ranging pattern's intended path (missions/bundled/make_track.py) as an
    untimed GPX route: the straight legs' ends and a point every 10 m round the turns."""
    import importlib.util
    from shapely.geometry import LineString
    spec_ = importlib.util.spec_from_file_location("make_track", BUNDLED / "make_track.py")
    mt = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(mt)
    n, e, _ = mt.centreline(mt.pattern())
    line = LineString(np.column_stack([n, e])[::40]).simplify(0.05)
    n, e = np.array(line.coords).T
    lat, lon = ned_to_geodetic(n, e, mt.CENTRE)
    pts = "\n".join(f'  <rtept lat="{a:.8f}" lon="{b:.8f}"/>' for a, b in zip(lat, lon))
    path.write_text('<?xml version="1.0"?>\n<gpx version="1.1" creator="bench_timing" '
                    'xmlns="http://www.topografix.com/GPX/1/1">\n <rte>\n' + pts + "\n </rte>\n</gpx>\n")


def free_ship() -> dict:
    spec = load_spec(BUNDLED / "survey.toml")
    with tempfile.TemporaryDirectory() as tmp:
        gpx = Path(tmp) / "route.gpx"
        _route_gpx(gpx)
        track = read_track(gpx, ship_speed_mps=2.5)
    spec = dataclasses.replace(spec, ship=dataclasses.replace(spec.ship, speed_mps=(1.5, 4.0)))
    closed = make_plan(track, spec, optimise=False)
    t0 = time.perf_counter()
    opt = optimise(closed, spec, track)
    wall = time.perf_counter() - t0
    ship = opt.summary["solver"]["ship_schedule"]
    return {"route_points": len(track.route or ()), "ship_speed_closed_form_mps": 2.5,
            "ship_speed_bounds_mps": [1.5, 4.0],
            "survey_closed_form_s": ship["closed_form_survey_s"], "survey_optimised_s": ship["survey_s"],
            "survey_shorter_s": ship["survey_shorter_s"],
            "survey_shorter_fraction": ship["survey_shorter_s"] / ship["closed_form_survey_s"],
            "stretch_speeds_mps": ship["stretch_speeds_mps"], "optimise_wall_s": wall,
            "energy_closed_form_j": sum(plan_energy_j(closed, spec.fleet).values()),
            "energy_optimised_j": sum(plan_energy_j(opt, spec.fleet).values()),
            "violations_optimised": _violations(opt, spec)}


def large() -> dict:
    from bench_plan import large_case
    with tempfile.TemporaryDirectory() as tmp:
        track, spec = large_case(Path(tmp))
    closed = make_plan(track, spec, optimise=False)
    t0 = time.perf_counter()
    opt = optimise(closed, spec, track)
    wall = time.perf_counter() - t0
    s = opt.summary["solver"]
    e0 = sum(plan_energy_j(closed, spec.fleet).values())
    return {"vehicles": len(opt.vehicles), "passes": len(opt.passes), "optimise_wall_s": wall, "target_s": 60.0,
            "ipopt_solve_s": s["solve_s"], "iterations": s["iterations"], "rounds": s["rounds"],
            "energy_saving": 1.0 - s["energy_total_j"] / e0, "kept_as_planned": s["kept_as_planned"],
            "violations_optimised": _violations(opt, spec)[:5]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-large", action="store_true")
    args = ap.parse_args()
    res = {"machine": {"python": platform.python_version(), "platform": platform.platform()}}
    res["bundled"] = bundled()
    b = res["bundled"]
    print(f"bundled {b['vehicles']} x {b['passes']}: energy {b['energy_closed_form_j'] / 1e3:.1f} kJ -> "
          f"{b['energy_optimised_j'] / 1e3:.1f} kJ ({b['energy_saving'] * 100:.1f}% less; target 20%; "
          f"floor {b['saving_available_at_floor'] * 100:.1f}%), optimise {b['optimise_wall_s_best']:.2f} s "
          f"(target 2 s), re-time {b['retime_warm_s_median'] * 1e3:.1f} ms median (target 200 ms), "
          f"violations {len(b['violations_optimised'])}")
    r = b["reshape"]
    print(f"  with reshape=True: {r['energy_saving'] * 100:.1f}% less in {r['optimise_wall_s']:.2f} s, "
          f"violations {len(r['violations'])}")
    res["free_ship"] = free_ship()
    f = res["free_ship"]
    print(f"free ship: survey {f['survey_closed_form_s']:.0f} s -> {f['survey_optimised_s']:.0f} s "
          f"({f['survey_shorter_s']:.0f} s, {f['survey_shorter_fraction'] * 100:.1f}% shorter), "
          f"violations {len(f['violations_optimised'])}")
    if not args.skip_large:
        res["large"] = large()
        g = res["large"]
        print(f"large {g['vehicles']} x {g['passes']}: optimise {g['optimise_wall_s']:.1f} s (target 60 s), "
              f"energy {g['energy_saving'] * 100:.1f}% less, violations {len(g['violations_optimised'])}")
    out = ROOT / "tests" / "bench" / "results" / "timing.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
