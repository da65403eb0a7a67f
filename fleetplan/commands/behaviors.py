"""`fleetplan behaviors check FILE.bhv`: what a MOOS-IvP behaviour file uses, and whether it runs.

Prints the behaviours (kind, name, line), the mode tree and the variables the file reads and
posts; exits 2 (one line per problem, naming file:line) on anything the helm cannot run:
an unimplemented behaviour type, a bad parameter, or an nsplug template given without values.
"""

from __future__ import annotations

import sys

from fleetplan.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("behaviors", help="MOOS-IvP behaviour files (.bhv)",
                              description="Work with MOOS-IvP behaviour files.")
    sub = p.add_subparsers(dest="behaviors_command", metavar="SUBCOMMAND")
    c = sub.add_parser("check", help="list what a .bhv file uses; exit 2 on what cannot run")
    c.add_argument("file", help="a MOOS-IvP .bhv file")
    c.add_argument("--var", action="append", default=None, metavar="NAME=VALUE",
                   help="nsplug value for a template (meta_*/plug_* files); repeatable")
    c.set_defaults(func=run_check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _vars(items):
    if items is None:
        return None
    out = {}
    for it in items:
        name, eq, value = it.partition("=")
        if not eq or not name.strip():
            raise UserError(f"--var wants NAME=VALUE, got '{it}'")
        out[name.strip()] = value
    return out


def run_check(args) -> int:
    from behaviors.bhv import build_behavior, read_bhv_file, registry

    bf = read_bhv_file(args.file, _vars(args.var))
    reg = registry()
    problems: list[str] = []
    print(f"{bf.path}: {len(bf.behaviors)} behaviours, {len(bf.modes.entries)} mode declarations"
          + (" (nsplug-expanded)" if bf.expanded else ""))
    print("behaviours:")
    for spec in bf.behaviors:
        status = "ok"
        if spec.kind not in reg:
            status = "NOT IMPLEMENTED"
            problems.append(f"{bf.path}:{spec.line}: behaviour type {spec.kind} "
                            f"('{spec.name or '?'}') is not implemented")
        else:
            try:
                build_behavior(spec, bf.path)
            except UserError as exc:
                status = "BAD CONFIG"
                problems.append(str(exc))
        print(f"  line {spec.line:4d}  {spec.kind:24s} {spec.name or '?':24s} {status}")
    if bf.modes:
        print("modes:")
        for line in bf.modes.describe():
            print(f"  {line}")
    if bf.initialize:
        print("initialize:")
        for var, val, deferred, n in bf.initialize:
            print(f"  {var} = {val}" + ("  (only if unset)" if deferred else ""))
    print("variables read:   " + (", ".join(bf.variables_read()) or "-"))
    print("variables posted: " + (", ".join(bf.variables_posted()) or "-"))
    if bf.undefined_macros:
        print("nsplug macros left undefined: " + ", ".join(bf.undefined_macros))
    if problems:
        for p in problems:
            print(f"fleetplan: error: {p}", file=sys.stderr)
        return 2
    print("all behaviours can run in the helm")
    return 0
