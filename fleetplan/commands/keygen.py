"""`fleetplan keygen FILE`: a new random fleet key (hex, owner-only permissions)."""

from __future__ import annotations

from pathlib import Path

from fleetplan.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("keygen", help="write a new fleet key file",
                              description="Write a new random 256-bit fleet key (hex) to FILE, readable by "
                                          "its owner only. Every mission and command of the fleet is "
                                          "authenticated with it (HMAC-SHA256); give the same file to the "
                                          "dispatcher and to every vehicle's agent.")
    p.add_argument("file", type=Path, metavar="FILE")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=run)


def run(args) -> int:
    from fleetplan.bus.auth import generate_key_file
    if args.file.exists() and not args.force:
        raise UserError("exists already (use --force to replace it)", path=args.file)
    try:
        generate_key_file(args.file)
    except OSError as exc:
        raise UserError(f"cannot write the key: {exc.strerror or exc}", path=args.file) from None
    print(f"fleet key written to {args.file}")
    return 0
