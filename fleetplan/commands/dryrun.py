"""`fleetplan dryrun PLAN_DIR --out RUN_DIR [--seed N]`: the plan flown by its agents in sim_stub.

PLAN_DIR holds a `plan.json` (from `fleetplan plan`) or a navigation course `course.toml`
(`fleetplan.course/1`, e.g. missions/bayview: one vehicle round the course among fixed
transponders). Writes the run directory of CONTRACTS.md whole or not at all.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fleetplan.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "dryrun", help="fly a plan with its vehicle agents against the simulator, faster than real time",
        description="Fly every vehicle of PLAN_DIR/plan.json with its agent (on-board filter, helm, "
                    "the paper's controllers) against sim_stub on a simulated clock, and write the run "
                    "directory: plan.json, ship.csv, vehicles/<name>/ (sensor logs, the agent's nav.csv, "
                    "truth.csv, helm.csv, mission.bhv), summary.json and run.png. PLAN_DIR may instead "
                    "hold a navigation course (course.toml, e.g. missions/bayview).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("plan_dir", type=Path, metavar="PLAN_DIR", help="directory with plan.json (or course.toml)")
    p.add_argument("--out", type=Path, required=True, metavar="RUN_DIR", help="run directory to write")
    p.add_argument("--seed", type=int, default=0, help="random seed of the simulated world")
    p.add_argument("--sim-config", type=Path, default=None, metavar="TOML",
                   help="sim_stub settings (missions/sim/*.toml); default: the built-in ones")
    p.add_argument("--vehicle", default=None, metavar="NAME_OR_TOML",
                   help="vehicle model (missions/vehicles/<name>.toml); default: the config's")
    p.add_argument("--ranges-every", type=float, default=None, metavar="S",
                   help="acoustic ranging interval (default: the config's; a course: its first interval)")
    p.add_argument("--laps", type=int, default=3, help="laps of a navigation course")
    p.add_argument("--no-picture", dest="picture", action="store_false", help="skip run.png")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes to step the agents in (1 or 2; the same results either way); "
                        "default: $FLEETPLAN_AGENT_WORKERS, else 2 on two or more cores unless the "
                        "load average is over twice their number, else 1")
    # the fleet over Zenoh (fleetplan.fleet): separate processes on loopback, in lockstep
    p.add_argument("--transport", choices=("inproc", "zenoh"), default="inproc",
                   help="zenoh: simulator, one agent process per vehicle and the dispatcher over Zenoh")
    p.add_argument("--endpoint", default=None, metavar="tcp/127.0.0.1:PORT",
                   help="with --transport zenoh: where the run's router listens (default: a free port)")
    p.add_argument("--fleet", default="dryrun", help="with --transport zenoh: the fleet's name")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="with --transport zenoh: lose:NAME@T, mute:NAME@T+D, ship-late:D@PASS (repeatable)")
    p.add_argument("--zenoh-config", type=Path, default=None, metavar="FILE",
                   help="with --transport zenoh: Zenoh's own configuration for every process")
    p.add_argument("--mavlink", action="append", default=[], metavar="NAME[=udp|tcp][,...]",
                   help="with --transport zenoh: fly these vehicles as MAVLink vehicles (the simulator "
                        "speaks MAVLink for them on a free 127.0.0.1 port, UDP unless =tcp; a bridge "
                        "process each stands in for the agent), e.g. --mavlink auv2,auv4=tcp")
    p.set_defaults(func=run)


def _ranging_override(args) -> dict | None:
    if args.ranges_every is None:
        return None
    if not args.ranges_every > 0:
        raise UserError("must be a positive number of seconds", key="--ranges-every")
    return {"ranging": {"interval_s": float(args.ranges_every)}}


def run(args) -> int:
    from fleetplan.dryrun import dry_run, fly_course, write_run
    from fleetplan.outdir import staged_output
    from fleetplan.progress import Progress

    plan_dir: Path = args.plan_dir
    if not plan_dir.exists():
        raise UserError("no such plan directory", path=plan_dir)
    if getattr(args, "transport", "inproc") == "zenoh":
        from fleetplan.fleet.cli_dryrun import run_zenoh
        return run_zenoh(args)
    if getattr(args, "fault", None):
        raise UserError("faults need --transport zenoh", key="--fault")
    if getattr(args, "mavlink", None):
        raise UserError("MAVLink vehicles need --transport zenoh (or `fleetplan mavlink dryrun` for the "
                        "in-process emulation without links)", key="--mavlink")
    if args.laps < 1:
        raise UserError("must be at least 1", key="--laps")
    if args.workers is not None and args.workers not in (1, 2):
        raise UserError(f"must be 1 or 2, not {args.workers}", key="--workers")
    course_file = plan_dir / "course.toml" if plan_dir.is_dir() else None
    plan_file = plan_dir / "plan.json" if plan_dir.is_dir() else plan_dir
    progress = Progress("dry run", 1.0, stream=sys.stderr)
    if course_file is not None and course_file.exists() and not plan_file.exists():
        from fleetplan.nav.course import load_course

        course = load_course(course_file)
        interval = args.ranges_every or course.range_intervals_s[0]
        if not interval > 0:
            raise UserError("must be a positive number of seconds", key="--ranges-every")
        overrides = None
        if args.sim_config is not None:
            from sim_stub.config import read_toml
            overrides = read_toml(args.sim_config)
        progress.total = course.length_m * args.laps / course.speed_mps + 60.0
        result = fly_course(course, interval_s=interval, seed=args.seed, laps=args.laps,
                            sim_overrides=overrides, progress=progress)
    else:
        from fleetplan.plan import read_plan
        from sim_stub.config import load_sim_config

        plan = read_plan(plan_file)
        if not plan.vehicles or not any(v.waypoints for v in plan.vehicles):
            raise UserError("the plan has no vehicles with waypoints", path=plan_file, key="vehicles")
        cfg = load_sim_config(args.sim_config, _ranging_override(args))
        from fleetplan.dryrun import sim_config_for
        cfg = sim_config_for(plan, cfg)
        t0 = min(v.waypoints[0].t for v in plan.vehicles if v.waypoints)
        t1 = max(v.waypoints[-1].t for v in plan.vehicles if v.waypoints)
        progress.total = max(t1 - t0, 1.0)
        result = dry_run(plan, seed=args.seed, sim_config=cfg, vehicle=args.vehicle, progress=progress,
                         workers=args.workers)
    progress.close()
    with staged_output(args.out) as stage:
        summary = write_run(result, stage, picture=args.picture)
    cov = summary.get("coverage")
    ne, ct = summary["nav_error_m"], summary["cross_track_m"]
    print(f"flew {summary['sim_s']:.0f} s in {summary['wall_s']:.1f} s ({summary['x_real_time']}x real time); "
          f"{summary['missions_complete']}/{summary['vehicles_total']} missions complete")
    print(f"nav error mean {ne['mean']} m (p95 {ne['p95']}); cross-track mean {ct['mean']} m (p95 {ct['p95']})"
          + (f"; coverage {100 * cov:.1f}%" if cov is not None else ""))
    print(f"wrote {args.out}/ (summary.json{', run.png' if args.picture else ''}, vehicles/)")
    return 0
