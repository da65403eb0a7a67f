"""`fleetplan demo`: the bundled mission, step by step, for a first look.

Steps run in order; each gets the demo's state (paths, the plan) and adds to it. Later issues
add the dry run and the signature processing as further steps.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = ROOT / "missions" / "bundled"


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="plan the bundled mission (a first look)",
                              description="Plan the bundled seven-AUV, four-heading mission in "
                                          "missions/bundled and say where the plan, its picture "
                                          "and the exports are.")
    p.add_argument("--out", type=Path, default=Path("fleetplan-demo") / "plan", metavar="DIR",
                   help="where to write the plan (default: ./fleetplan-demo/plan)")
    p.add_argument("--mission", type=Path, default=BUNDLED, metavar="DIR",
                   help="a mission directory holding ship_track.csv and survey.toml (default: the bundled one)")
    p.add_argument("--no-optimise", dest="optimise", action="store_false",
                   help="keep the closed-form timing")
    p.set_defaults(func=run)


def step_plan(state: dict) -> None:
    from fleetplan.commands.plan import plan_to_directory
    mission = state["mission"]
    print(f"[plan] {mission / 'ship_track.csv'} + {mission / 'survey.toml'}")
    plan, spec, written = plan_to_directory(mission / "ship_track.csv", mission / "survey.toml",
                                            state["out"], optimise=state["optimise"])
    state.update(plan=plan, spec=spec, written=written)
    out = state["out"]
    print(f"[plan] plan:    {out / 'plan.json'}")
    if (out / "plan.png") in written:
        print(f"[plan] picture: {out / 'plan.png'}")
    exports = sorted(p.name for p in written if p.name not in ("plan.json", "plan.png"))
    if exports:
        print(f"[plan] exports: {out}/ ({', '.join(exports[:6])}{', ...' if len(exports) > 6 else ''})")


STEPS = [("plan", step_plan)]


def run(args) -> int:
    state = {"mission": args.mission, "out": args.out, "optimise": args.optimise}
    for _name, step in STEPS:
        step(state)
    return 0
