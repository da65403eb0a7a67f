"""Planner speed: the bundled 7-vehicle, 4-heading mission and a 50-vehicle, 8-pass one.

    python tests/bench/bench_plan.py

Targets (issue 2, on 2 cores): bundled under 2 s wall, large under 30 s. Both run the
closed-form planner with its full validation (`optimise=False`), in this process, after one
warm-up import; the large track is generated (8 headings, 45° apart, through one centre).
Writes tests/bench/results/plan.json.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.planner import make_plan  # noqa: E402
from fleetplan.spec import load_spec  # noqa: E402
from fleetplan.tracks import read_track  # noqa: E402


def _make_track_module():
    spec = importlib.util.spec_from_file_location("make_track", ROOT / "missions" / "bundled" / "make_track.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def large_case(tmp: Path):
    mt = _make_track_module()
    data = mt.make(seed=7, headings_deg=[0, 45, 90, 135, 180, 225, 270, 315], half_leg_m=500.0,
                   turn_radius_m=300.0, lead_in_m=1200.0, run_off_m=200.0)
    track_path = tmp / "large_track.csv"
    mt.write_csv(track_path, *data)
    base = load_spec(ROOT / "missions" / "bundled" / "survey.toml")
    survey = dataclasses.replace(base.survey, headings_deg=(0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0),
                                 lanes=50, calibration=True)
    fleet = dataclasses.replace(base.fleet, vehicles=tuple(f"auv{i}" for i in range(1, 51)),
                                endurance_s=6 * 3600.0)
    area = dataclasses.replace(base.area, polygon=(), keep_out=())
    spec = dataclasses.replace(base, survey=survey, fleet=fleet, area=area)
    return read_track(track_path), spec


def timed(track, spec, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = make_plan(track, spec, optimise=False)
        out.append(time.perf_counter() - t0)
    return out, plan


def main() -> None:
    bundled = ROOT / "missions" / "bundled"
    t0 = time.perf_counter()
    track = read_track(bundled / "ship_track.csv")
    spec = load_spec(bundled / "survey.toml")
    read_s = time.perf_counter() - t0
    small, plan_s = timed(track, spec, 3)
    with tempfile.TemporaryDirectory() as tmp:
        ltrack, lspec = large_case(Path(tmp))
        large, plan_l = timed(ltrack, lspec, 1)
    res = {
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "bundled": {"vehicles": len(plan_s.vehicles), "passes": len(plan_s.passes),
                    "grid_points": len(plan_s.grid), "read_s": read_s,
                    "plan_wall_s": small, "plan_wall_s_best": min(small), "target_s": 2.0,
                    "mission_duration_s": plan_s.summary["duration_s"]},
        "large": {"vehicles": len(plan_l.vehicles), "passes": len(plan_l.passes),
                  "grid_points": len(plan_l.grid), "plan_wall_s": large[0], "target_s": 30.0,
                  "mission_duration_s": plan_l.summary["duration_s"]},
    }
    out = ROOT / "tests" / "bench" / "results" / "plan.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1) + "\n")
    b, l = res["bundled"], res["large"]
    print(f"bundled: {b['vehicles']} vehicles, {b['passes']} passes, {b['grid_points']} grid points: "
          f"plan {b['plan_wall_s_best']:.2f} s best of 3 (target {b['target_s']} s), read {read_s:.2f} s")
    print(f"large:   {l['vehicles']} vehicles, {l['passes']} passes, {l['grid_points']} grid points: "
          f"plan {l['plan_wall_s']:.2f} s (target {l['target_s']} s), mission {l['mission_duration_s'] / 3600:.2f} h")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
