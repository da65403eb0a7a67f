"""`fleetplan dispatch PLAN_DIR --fleet FLEET --connect ENDPOINT --key FILE`: the fleet's dispatcher."""

from __future__ import annotations

import sys
from pathlib import Path

from fleetplan.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("dispatch", help="deliver missions, start, follow and re-time the fleet",
                              description="Deliver every vehicle its behaviour set and wait for every "
                                          "acknowledgement, deploy them together, follow their reports, "
                                          "re-time the remaining legs when the ship runs early or late, "
                                          "detect lost vehicles (liveliness) and report what they leave "
                                          "uncovered. Or, with --send, one fleet-wide command.")
    p.add_argument("plan_dir", type=Path, metavar="PLAN_DIR")
    p.add_argument("--fleet", required=True)
    p.add_argument("--connect", required=True, action="append", metavar="ENDPOINT")
    p.add_argument("--key", required=True, type=Path, metavar="FILE", help="the fleet key (fleetplan keygen)")
    p.add_argument("--mode", choices=("client", "peer"), default="client")
    p.add_argument("--zenoh-config", type=Path, metavar="FILE")
    p.add_argument("--sim", action="store_true", help="dry run: keep the simulator's clock (lockstep)")
    p.add_argument("--out", type=Path, metavar="DIR", help="where to write dispatch.json and the status log")
    p.add_argument("--send", choices=("HOLD", "RESUME", "ABORT", "RETURN"),
                   help="send this fleet-wide command and exit")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="give up after S seconds (wall)")
    p.add_argument("--quiet", action="store_true", help="no status line on the terminal")
    p.set_defaults(func=run)


def run(args) -> int:
    import time

    from fleetplan.bus.auth import load_key
    from fleetplan.fleet.dispatcher import Dispatcher
    from fleetplan.plan import read_plan

    plan = read_plan(args.plan_dir)
    key = load_key(args.key)
    log = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    d = Dispatcher(plan, args.fleet, key, connect=args.connect, mode=args.mode, config_file=args.zenoh_config,
                   sim=args.sim, out=args.out, terminal=False if args.quiet else None, log=log)
    try:
        if args.send:
            time.sleep(0.5)            # let the session reach the router before publishing
            d.command(args.send)
            time.sleep(0.5)
            print(f"{args.send} sent to fleet {args.fleet}")
            return 0
        try:
            d.wait_alive(min(args.timeout or 120.0, 120.0))
            d.deliver(timeout_s=60.0)
        except TimeoutError as exc:
            raise UserError(str(exc), key="fleet") from None
        d.run(args.timeout)
    finally:
        d.close()
    return 0
