"""`fleetplan sim PLAN_DIR --fleet FLEET --listen ENDPOINT --out RUN_DIR`: the world as a Zenoh process."""

from __future__ import annotations

import sys
from pathlib import Path

from fleetplan.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("sim", help="the simulated world as a Zenoh process (dry runs)",
                              description="Run sim_stub's world for a plan as the dry run's Zenoh router, "
                                          "listening on ENDPOINT only. It owns the simulated clock and "
                                          "steps every agent in lockstep; commands reach vehicles "
                                          "through its acoustic link model. Writes the run directory.")
    p.add_argument("plan_dir", type=Path, metavar="PLAN_DIR")
    p.add_argument("--fleet", required=True)
    p.add_argument("--listen", required=True, action="append", metavar="ENDPOINT",
                   help="where the run's router listens, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--out", type=Path, required=True, metavar="RUN_DIR")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="lose:NAME@T, mute:NAME@T+D or ship-late:D@PASS (repeatable)")
    p.add_argument("--sim-config", type=Path, metavar="FILE", help="a sim_stub configuration (TOML)")
    p.add_argument("--zenoh-config", type=Path, metavar="FILE")
    p.add_argument("--timeout", type=float, default=3600.0, metavar="S", help="wait this long for the fleet")
    p.add_argument("--t-stop", type=float, default=None, metavar="T", help="stop at sim time T")
    p.add_argument("--no-picture", dest="picture", action="store_false")
    p.add_argument("--mavlink", action="append", default=[], metavar="NAME=DEVICE",
                   help="this vehicle speaks MAVLink on DEVICE (the vehicle's side, e.g. udpin:127.0.0.1:14562 "
                        "or tcpin:127.0.0.1:5762) and is flown by its autopilot over the mission uploaded "
                        "to it (no agent; its bridge, `fleetplan mavlink bridge --sim`, is brought level with "
                        "the sim clock by a TIMESYNC handshake each sim second) (repeatable)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fleetplan.fleet.faults import check_faults, parse_fault
    from fleetplan.fleet.sim_node import SimNode
    from fleetplan.outdir import staged_output
    from fleetplan.plan import read_plan

    plan = read_plan(args.plan_dir)
    faults = [parse_fault(f) for f in args.fault]
    check_faults(faults, [v.name for v in plan.vehicles], [p.index for p in plan.passes])
    from fleetplan.mavlink.fleet import parse_mapping

    mavlink = parse_mapping(args.mavlink, plan=plan)
    log = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    with staged_output(args.out) as stage:
        node = SimNode(plan, args.fleet, listen=args.listen, seed=args.seed, faults=faults,
                       sim_config=args.sim_config, config_file=args.zenoh_config, out=stage,
                       t_stop=args.t_stop, log=log, picture=args.picture, mavlink=mavlink)
        try:
            summary = node.run(ready_timeout_s=min(args.timeout, 120.0))
        except TimeoutError as exc:
            raise UserError(str(exc), key="fleet") from None
        finally:
            node.close()
    log(f"sim: coverage {summary.get('coverage')}, sim {summary.get('sim_s')} s in {summary.get('wall_s')} s")
    return 0
