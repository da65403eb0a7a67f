"""`fleetplan agent --name NAME --fleet FLEET --connect ENDPOINT --key FILE`: a vehicle's agent on Zenoh."""

from __future__ import annotations

import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("agent", help="a vehicle agent as a Zenoh process",
                              description="Run one vehicle's agent: it takes its mission from the "
                                          "dispatcher (acknowledged), obeys only its fleet's dispatcher "
                                          "(every mission and command authenticated with the fleet key), "
                                          "reports nav and status and holds a liveliness token. It "
                                          "connects; it never listens.")
    p.add_argument("--name", required=True, help="the vehicle's name in the plan")
    p.add_argument("--fleet", required=True, help="the fleet's name (the key-expression prefix)")
    p.add_argument("--connect", required=True, action="append", metavar="ENDPOINT",
                   help="a Zenoh router or peer to connect to, e.g. tcp/10.0.0.1:7447 (repeatable)")
    p.add_argument("--key", required=True, type=Path, metavar="FILE", help="the fleet key (fleetplan keygen)")
    p.add_argument("--mode", choices=("client", "peer"), default="client", help="Zenoh mode (default client)")
    p.add_argument("--zenoh-config", type=Path, metavar="FILE", help="Zenoh's own configuration (TLS, access control)")
    p.add_argument("--sim", action="store_true",
                   help="dry run: the vehicle is the simulator's (`fleetplan sim`), in lockstep over Zenoh")
    p.add_argument("--dispatcher", default="dispatcher", help="the sender name to obey (default dispatcher)")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="give up after S seconds (wall)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fleetplan.bus.auth import load_key
    from fleetplan.fleet.agent_node import AgentNode

    key = load_key(args.key)
    node = AgentNode(args.name, args.fleet, key, connect=args.connect, mode=args.mode,
                     config_file=args.zenoh_config, sim=args.sim, dispatcher=args.dispatcher,
                     log=lambda text: print(text, file=sys.stderr, flush=True))
    try:
        node.run(args.timeout)
    finally:
        node.close()
    return 0
