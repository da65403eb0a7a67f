"""`fleetplan nav LOG_DIR --filter onboard|post --out NAV.csv`: run a navigation filter over a log."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from fleetplan.errors import UserError

FILTERS = ("onboard", "post")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "nav", help="run a navigation filter over one vehicle's log directory",
        description="Replay a vehicle log directory (meta.json + CSV streams) through the on-board "
                    "EKF (causal, as the vehicle ran it) or the post-processing smoother, and write "
                    "nav.csv (t, north_m, east_m, depth_m, heading_deg, and more).")
    p.add_argument("log_dir", metavar="LOG_DIR", help="a vehicle log directory")
    p.add_argument("--filter", choices=FILTERS, default="onboard",
                   help="onboard: the vehicle's causal EKF; post: the smoother (default onboard)")
    p.add_argument("--out", required=True, metavar="NAV.csv", help="where to write nav.csv")
    p.set_defaults(func=run)


def _write_atomic(path: Path, table: dict[str, np.ndarray], comment: str) -> None:
    """Write beside the target then rename: a reader never sees half a file."""
    from fleetplan.csvio import write_csv

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    os.close(fd)
    try:
        write_csv(tmp, table, comment=comment)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def run(args: argparse.Namespace) -> int:
    from fleetplan.vlog import read_vlog

    out = Path(args.out)
    if out.is_dir():
        raise UserError("--out must be a file path (NAV.csv), not a directory", path=out)
    log = read_vlog(args.log_dir)
    if args.filter == "onboard":
        from fleetplan.nav.onboard import run_onboard, usable

        usable(log)
        table = run_onboard(log)
        stats = table.pop("_stats", {})
        comment = (f"fleetplan on-board EKF replay of {log.source} (vehicle {log.vehicle})\n"
                   + "faults: " + (", ".join(f"{k}={v}" for k, v in sorted(stats.items())) or "none"))
    else:
        try:
            from fleetplan.nav.post import smooth_log
        except ImportError as exc:
            raise UserError(f"the post-processing filter is not available in this install ({exc})",
                            key="--filter") from None
        table = smooth_log(log)
        table = {k: v for k, v in table.items() if not k.startswith("_")}
        stats = {}
        comment = f"fleetplan post-processing smoother over {log.source} (vehicle {log.vehicle})"
    if not len(table.get("t", ())):
        raise UserError("no navigation rows: the log has no compass, speed or depth stream",
                        path=log.source)
    _write_atomic(out, table, comment)
    n = len(table["t"])
    faults = sum(v for k, v in stats.items() if "rejected" in k or "stale" in k or "unknown" in k)
    print(f"wrote {out} ({n} rows, {args.filter} filter"
          + (f", {faults} readings rejected" if faults else "") + ")", file=sys.stderr)
    return 0
