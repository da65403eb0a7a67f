"""`fleetplan demo`: the bundled mission, step by step, for a first look.

Steps run in order; each gets the demo's state (paths, the plan) and adds to it. Later issues
add the dry run and the signature processing as further steps.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = ROOT / "missions" / "bundled"


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="plan, dry-run and process the bundled mission (a first look)",
                              description="Plan the bundled seven-AUV, four-heading mission in "
                                          "missions/bundled and say where the plan, its picture "
                                          "and the exports are; then dry-run it (agents against "
                                          "sim_stub) and process the run's logs. Everything goes "
                                          "into DIR: DIR/plan, DIR/run, DIR/signature.")
    p.add_argument("--out", type=Path, default=Path("fleetplan-demo"), metavar="DIR",
                   help="the demo's directory, holding plan/, run/ and signature/ (default: ./fleetplan-demo)")
    p.add_argument("--mission", type=Path, default=BUNDLED, metavar="DIR",
                   help="a mission directory holding ship_track.csv and survey.toml (default: the bundled one)")
    p.add_argument("--no-optimise", dest="optimise", action="store_false",
                   help="keep the closed-form timing")
    p.add_argument("--steps", default="plan,dryrun,process", metavar="LIST",
                   help="the steps to run, in order (plan is always run)")
    p.set_defaults(func=run)


def step_plan(state: dict) -> None:
    from fleetplan.commands.plan import plan_to_directory
    mission = state["mission"]
    print(f"[plan] {mission / 'ship_track.csv'} + {mission / 'survey.toml'}")
    out = state["out"] / "plan"
    plan, spec, written = plan_to_directory(mission / "ship_track.csv", mission / "survey.toml",
                                            out, optimise=state["optimise"])
    state.update(plan=plan, spec=spec, written=written)
    print(f"[plan] plan:    {out / 'plan.json'}")
    if (out / "plan.png") in written:
        print(f"[plan] picture: {out / 'plan.png'}")
    exports = sorted(p.name for p in written if p.name not in ("plan.json", "plan.png"))
    if exports:
        print(f"[plan] exports: {out}/ ({', '.join(exports[:6])}{', ...' if len(exports) > 6 else ''})")


def step_dryrun(state: dict) -> None:
    from fleetplan.dryrun import dry_run, write_run
    from fleetplan.outdir import staged_output
    from fleetplan.progress import Progress

    run_dir = state["out"] / "run"
    plan = state["plan"]
    t0 = min(v.waypoints[0].t for v in plan.vehicles if v.waypoints)
    t1 = max(v.waypoints[-1].t for v in plan.vehicles if v.waypoints)
    print(f"[dryrun] flying {len(plan.vehicles)} vehicles for {t1 - t0:.0f} s of simulated time")
    progress = Progress("[dryrun]", t1 - t0)
    result = dry_run(plan, seed=0, progress=progress)
    progress.close()
    with staged_output(run_dir) as stage:
        summary = write_run(result, stage)
    state["run_dir"] = run_dir
    cov = summary.get("coverage")
    print(f"[dryrun] run:     {run_dir}/ ({summary['x_real_time']}x real time; coverage "
          f"{'-' if cov is None else f'{100 * cov:.1f}%'}, nav error mean {summary['nav_error_m']['mean']} m, "
          f"cross-track mean {summary['cross_track_m']['mean']} m)")
    print(f"[dryrun] picture: {run_dir / 'run.png'}")


def step_process(state: dict) -> None:
    if "run_dir" not in state:
        return                      # nothing flown to process
    try:
        from fleetplan.commands.process import process
    except ImportError:
        return
    out = state["out"] / "signature"
    print(f"[process] {state['run_dir']} -> {out}")
    result = process(state["run_dir"], out)
    for line in result.get("lines", []):
        print(f"[process] {line}")


STEPS = [("plan", step_plan), ("dryrun", step_dryrun), ("process", step_process)]


def run(args) -> int:
    state = {"mission": args.mission, "out": args.out, "optimise": args.optimise}
    wanted = {w.strip() for w in getattr(args, "steps", "plan,dryrun,process").split(",") if w.strip()}
    unknown = wanted - {name for name, _ in STEPS}
    if unknown:
        from fleetplan.errors import UserError
        raise UserError(f"unknown step(s) {', '.join(sorted(unknown))}; the steps are "
                        f"{', '.join(name for name, _ in STEPS)}", key="--steps")
    for name, step in STEPS:
        if name == "plan" or name in wanted:
            step(state)
    return 0
