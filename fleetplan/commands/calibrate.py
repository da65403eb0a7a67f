"""`fleetplan calibrate LOG_DIR`: fit each magnetometer's gain and offsets from its calibration circle.

LOG_DIR is one vehicle log directory or a run directory (then every vehicle, compared; the
plan's `calibrate` legs guide the search and `reference.csv` gives the field magnitude).
Prints the fit and writes `calibration.json` (CONTRACTS.md) atomically.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from fleetplan import magcal
from fleetplan.errors import UserError
from fleetplan.vlog import read_vlog


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="magnetometer calibration from the calibration circle",
                              description="Fit calibrated = gain . (raw - offset) so the field keeps one "
                                          "magnitude over the calibration circle, aligned with the body axes.")
    p.add_argument("log_dir", metavar="LOG_DIR", help="a vehicle log directory or a run directory")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="where to write calibration.json (default: LOG_DIR/calibration.json)")
    p.add_argument("--reference", default=None, metavar="CSV",
                   help="reference magnetometer (t, b_total_nT) for the field magnitude (default: the run's "
                        "reference.csv, else IGRF)")
    p.set_defaults(func=run)


def run(args) -> int:
    src = Path(args.log_dir)
    if not src.is_dir():
        raise UserError("not a directory", path=src)
    spans_by: dict[str, list] = {}
    reference = None
    if (src / "meta.json").exists():
        logs = {None: read_vlog(src, streams=("mag", "compass", "attitude", "depth"))}
        logs = {lg.vehicle: lg for lg in logs.values()}
    elif (src / "vehicles").is_dir():
        from fleetplan.rundir import read_rundir
        rd = read_rundir(src, streams=("mag", "compass", "attitude", "depth"))
        logs = rd.vehicles
        reference = rd.reference
        from fleetplan.commands.process import _cal_spans
        spans_by = {n: _cal_spans(rd.plan, n) for n in logs}
    else:
        raise UserError("neither a vehicle log (meta.json) nor a run directory (vehicles/)", path=src)
    if args.reference:
        from fleetplan.csvio import read_csv
        tab = read_csv(args.reference, required=("t", "b_total_nT"), monotonic="t")
        reference = (tab["t"], tab["b_total_nT"])
    cals = {}
    failed = {}
    for name, log in logs.items():
        try:
            cals[name] = magcal.calibrate_log(log, reference=reference, spans=spans_by.get(name))
        except ValueError as exc:
            failed[name] = str(exc)
    if not cals:
        detail = "; ".join(f"{n}: {m}" for n, m in failed.items())
        raise UserError(f"no vehicle could be calibrated ({detail})", path=src)
    print(f"{'vehicle':<10} {'residual nT':>11} {'swing nT':>9} {'raw swing':>9} {'binned':>7} {'|offset| nT':>11} "
          f"{'align nT':>9} {'rot deg':>7}  weak axes")
    for row in magcal.compare(cals):
        print(f"{row['vehicle']:<10} {row['residual_nT']:>11.1f} {row['swing_nT']:>9.1f} {row['raw_swing_nT']:>9.0f} "
              f"{row['swing_binned_nT']:>7.1f} {row['offset_nT']:>11.0f} {row['alignment_residual_nT']:>9.0f} {row['rotation_deg']:>7.2f}  "
              f"{','.join(row['poorly_excited']) or '-'}")
    for name, msg in failed.items():
        print(f"{name:<10} not calibrated: {msg}")
    for name, c in cals.items():
        for note in c.notes:
            print(f"{name}: {note}")
        print(f"{name}: field {c.field_nT:.0f} nT from {c.field_source}; manoeuvre "
              f"{c.t_span[0]:.1f}-{c.t_span[1]:.1f} s ({c.n_samples} samples)")
    out = Path(args.out) if args.out else src / "calibration.json"
    from fleetplan.commands.process import _clean
    text = json.dumps(_clean({n: c.to_json() for n, c in cals.items()}), indent=1) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    print(f"wrote {out}")
    return 0 if not failed else 1
