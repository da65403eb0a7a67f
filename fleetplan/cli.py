"""The `fleetplan` command line: argparse at the edge, one module per command in `fleetplan.commands`.

Each module in `fleetplan/commands/` exposes `register(subparsers)`, which adds its parser and
sets `func=run` (a function of the parsed arguments returning an exit status).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from fleetplan import __version__, commands
from fleetplan.errors import UserError


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """All commands' parsers, or just `only`'s: a command need not pay for the others' imports."""
    parser = argparse.ArgumentParser(
        prog="fleetplan",
        description="Plan and run a magnetic signature survey of a surface ship with a formation of AUVs.",
    )
    parser.add_argument("--version", action="version", version=f"fleetplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_") or (only is not None and info.name != only):
            continue
        module = importlib.import_module(f"fleetplan.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    names = {m.name for m in pkgutil.iter_modules(commands.__path__)}
    parser = build_parser(argv[0] if argv and argv[0] in names else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        status = args.func(args)
    except UserError as exc:
        print(f"fleetplan: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fleetplan: interrupted", file=sys.stderr)
        return 130
    return 0 if status is None else int(status)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
