"""`fleetplan dryrun ... --transport zenoh`: the dry run as separate processes over Zenoh
(`fleetplan.commands.dryrun` hands over to `run_zenoh`)."""

from __future__ import annotations

from fleetplan.errors import UserError


def run_zenoh(args) -> int:
    from fleetplan.fleet.faults import check_faults, parse_fault
    from fleetplan.fleet.zenoh_dryrun import parse_mavlink_names, zenoh_dry_run
    from fleetplan.plan import read_plan

    plan_file = args.plan_dir / "plan.json" if args.plan_dir.is_dir() else args.plan_dir
    if not plan_file.exists():
        raise UserError("--transport zenoh flies a plan (plan.json), not a navigation course", path=plan_file)
    if args.vehicle is not None or args.ranges_every is not None:
        raise UserError("--vehicle and --ranges-every are not supported with --transport zenoh "
                        "(use --sim-config)", key="--transport")
    plan = read_plan(plan_file)
    check_faults([parse_fault(f) for f in args.fault], [v.name for v in plan.vehicles],
                 [p.index for p in plan.passes])
    mavlink = parse_mavlink_names(getattr(args, "mavlink", None), [v.name for v in plan.vehicles])
    summary = zenoh_dry_run(plan_file.parent, args.out, endpoint=args.endpoint, fleet=args.fleet, seed=args.seed,
                            faults=args.fault, sim_config=args.sim_config, zenoh_config=args.zenoh_config,
                            picture=args.picture, mavlink=mavlink)
    cov = summary.get("coverage")
    print(f"flew {summary['sim_s']:.0f} s in {summary['wall_s']:.1f} s ({summary['x_real_time']}x real time) "
          f"over Zenoh; {summary['missions_complete']}/{summary['vehicles_total']} missions complete"
          + (f"; coverage {100 * cov:.1f}%" if cov is not None else ""))
    for lost in summary.get("lost", []):
        print(f"lost: {lost['vehicle']} at t = {lost['t']:.1f} s, {lost.get('uncovered_points', '?')} grid points "
              f"uncovered; " + "; ".join(x["note"] for x in lost.get("extra_passes", [])))
    for r in summary.get("retimed", []):
        print(f"re-timed: pass {r['pass']} gate {r['delta_s']:+.1f} s at t = {r['t']:.1f} s")
    rej = {k: v for k, v in summary.get("rejected_messages", {}).items() if v}
    if rej:
        print("rejected messages: " + ", ".join(f"{k} {v}" for k, v in rej.items()))
    for name, rec in summary.get("mavlink", {}).items():
        v = summary.get("vehicles", {}).get(name, {})
        print(f"MAVLink: {name} on {rec['device']}: {rec['items_held']} items held, {rec['uploads']} upload(s), "
              f"{rec['speed_commands']} speed commands, coverage {v.get('coverage')}")
    print(f"wrote {args.out}/ (summary.json, dispatch.json, vehicles/, logs/)")
    return 0
