"""`fleetplan plan TRACK --survey SPEC.toml --out PLAN_DIR`: plan a survey, write plan.json + exports."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from fleetplan.outdir import staged_output
from fleetplan.plan import Plan, write_plan
from fleetplan.spec import SurveySpec


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plan", help="plan a survey from a ship track and a survey spec",
        description="Find the passes on the ship's track, lay out the formation, time every grid "
                    "point from the real track, join everything with feasible transits and write "
                    "PLAN_DIR/plan.json with the exports (MOOS .bhv/.moos, QGC .plan, WPL 110, "
                    "schedule.csv, plan.geojson, plan.png).")
    p.add_argument("track", type=Path, metavar="TRACK", help="ship track: CSV, NMEA 0183, GPX or RTZ")
    p.add_argument("--survey", type=Path, required=True, metavar="SPEC.toml", help="survey spec (TOML)")
    p.add_argument("--out", type=Path, required=True, metavar="PLAN_DIR", help="directory for the plan")
    p.add_argument("--ship-speed", type=float, default=None, metavar="MPS",
                   help="ship speed for an untimed route (GPX route, RTZ without schedule)")
    p.add_argument("--no-optimise", dest="optimise", action="store_false",
                   help="keep the closed-form timing instead of optimising it (fleetplan.timing)")
    p.set_defaults(func=run)


def plan_to_directory(track_path: Path, spec_path: Path, out: Path, *, ship_speed_mps=None,
                      optimise: bool = True, stream=None) -> tuple[Plan, SurveySpec, list[Path]]:
    """Read, plan, validate and write: the directory appears whole or not at all."""
    from fleetplan.planner import make_plan
    from fleetplan.spec import load_spec
    from fleetplan.tracks import read_track

    stream = stream or sys.stdout
    spec = load_spec(spec_path)
    track = read_track(track_path, ship_speed_mps=ship_speed_mps)
    for note in track.report:
        print(f"track: {note}", file=stream)
    t0 = time.perf_counter()
    plan = make_plan(track, spec, optimise=optimise)
    wall = time.perf_counter() - t0
    with staged_output(out) as stage:
        write_plan(stage / "plan.json", plan)
        written = [out / "plan.json"]
        try:
            from fleetplan.exports import write_exports
        except ImportError as exc:
            print(f"exports unavailable ({exc}); wrote plan.json only", file=stream)
        else:
            written += [out / Path(p).name for p in write_exports(plan, spec, stage)]
    _summary(plan, out, written, wall, optimise, stream)
    return plan, spec, written


def _summary(plan: Plan, out: Path, written: list[Path], wall_s: float, optimise: bool, stream) -> None:
    s = plan.summary
    print(f"passes found: {len(plan.passes)}", file=stream)
    for p in plan.passes:
        x = p.extra
        miss = x.get("centre_miss_m")
        miss_txt = f", {miss:.1f} m from the range centre" if miss is not None else ""
        print(f"  pass {p.index}: heading {p.heading_deg:g}° (ship {x.get('ship_heading_deg', p.heading_deg):.1f}° "
              f"at {x.get('ship_speed_mps', 0):.2f} m/s), gate t={p.t_gate:.0f} s{miss_txt}, "
              f"lanes within {x.get('lane_error_m', 0):.2f} m", file=stream)
    names = [v.name for v in plan.vehicles]
    print(f"vehicles: {len(names)} ({', '.join(names[:8])}{', ...' if len(names) > 8 else ''}), "
          f"{len(plan.grid)} grid points", file=stream)
    per = s.get("vehicles", {})
    if per:
        dist = max(v["distance_m"] for v in per.values())
        print(f"duration: {s['duration_s'] / 60:.1f} min; longest vehicle path {dist / 1000:.2f} km",
              file=stream)
    for note in s.get("notes", []):
        print(f"note: {note}", file=stream)
    timing = str(s.get("timing", "closed-form"))
    if optimise and not timing.startswith("optimised"):
        print(f"timing: {timing} — fell back to the closed-form plan", file=stream)
    else:
        print(f"timing: {timing}", file=stream)
    print(f"planned in {wall_s:.2f} s", file=stream)
    print(f"wrote {out / 'plan.json'} and {len(written) - 1} export file(s) in {out}", file=stream)
    png = out / "plan.png"
    if png in written:
        print(f"picture: {png}", file=stream)


def run(args) -> int:
    plan_to_directory(args.track, args.survey, args.out, ship_speed_mps=args.ship_speed,
                      optimise=args.optimise)
    return 0
