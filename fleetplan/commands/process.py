"""`fleetplan process RUN_DIR --out OUT_DIR`: navigation, magnetometer calibration, signature map.

The thin shell: read the run directory, run the pure steps (fleetplan.nav.post, magcal,
lowpass, signature, dipoles) per vehicle in parallel, write everything into a staged output
directory that appears whole or not at all.
"""

from __future__ import annotations

import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from fleetplan import geomag, lowpass, magcal, signature
from fleetplan.csvio import write_csv
from fleetplan.errors import UserError
from fleetplan.outdir import staged_output
from fleetplan.progress import Progress
from fleetplan.rundir import RunDir, read_rundir


def register(subparsers) -> None:
    p = subparsers.add_parser("process", help="post-process a run: nav, magnetometer calibration, signature map",
                              description="Post-process a run directory (plan.json, ship.csv, vehicles/, "
                                          "optional reference.csv) into the ship's signature map.")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--out", required=True, metavar="OUT_DIR")
    p.add_argument("--radius", type=float, default=None, metavar="M",
                   help="gridding support radius (default: the plan's position tolerance)")
    p.add_argument("--far", type=float, default=2.5, metavar="LENGTHS",
                   help="ambient from samples beyond this many ship lengths (default 2.5)")
    p.add_argument("--predict-depths", default=None, metavar="D1,D2",
                   help="depths (m) at which the dipole model predicts the signature (default 1.5x, 2x survey depth)")
    p.add_argument("--calibration", default=None, metavar="FILE",
                   help="use this calibration.json instead of fitting the manoeuvre")
    p.add_argument("--jobs", type=int, default=None, help="vehicles processed in parallel (default: 2 or cores)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG maps")
    p.set_defaults(func=run)


def run(args) -> int:
    depths = None
    if args.predict_depths:
        try:
            depths = [float(v) for v in args.predict_depths.split(",") if v.strip()]
        except ValueError:
            raise UserError(f"'{args.predict_depths}' is not a list of depths", key="--predict-depths") from None
    cal_override = None
    if args.calibration:
        cal_override = read_calibration(Path(args.calibration))
    result = process(args.run_dir, args.out, radius_m=args.radius, far_lengths=args.far, predict_depths=depths,
                     calibration=cal_override, jobs=args.jobs, plots=not args.no_plots)
    for line in result["lines"]:
        print(line)
    return 0


def read_calibration(path: Path) -> dict[str, magcal.MagCalibration]:
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"cannot read: {exc.strerror or exc}", path=path) from None
    except json.JSONDecodeError as exc:
        raise UserError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    out = {}
    for name, c in doc.items():
        try:
            cal = magcal.MagCalibration.from_json(c)
            if cal.gain.shape != (3, 3) or cal.offset.shape != (3,):
                raise ValueError
        except (KeyError, TypeError, ValueError):
            raise UserError("needs 'gain' (3x3) and 'offset' (3)", path=path, key=name) from None
        out[name] = cal
    return out


# ----------------------------------------------------------------------------- per vehicle

def _cal_spans(plan, name):
    try:
        wps = plan.vehicle(name).waypoints
    except KeyError:
        return []
    spans: list[list[float]] = []
    for i, w in enumerate(wps):
        if w.leg != "calibrate":
            continue
        end = wps[i + 1].t if i + 1 < len(wps) else w.t
        if spans and w.t <= spans[-1][1] + 1e-6:
            spans[-1][1] = end       # consecutive calibrate legs are one manoeuvre
        else:
            spans.append([w.t, end])
    return [(a, b) for a, b in spans]


def vehicle_job(log_dir, reference, spans, calibration=None) -> dict:
    """Everything one vehicle's log gives: smoothed nav, calibration, filtered total field."""
    from fleetplan.nav.post import smooth
    from fleetplan.rundir import read_vlog_fast

    try:
        log = read_vlog_fast(log_dir)
    except UserError as exc:  # crosses a process boundary as its message
        return {"error": str(exc)}
    out: dict = {"vehicle": log.vehicle, "notes": []}
    nav = None
    try:
        pn = smooth(log)
        nav = pn.columns
        out["nav"] = nav
        out["nav_report"] = pn.report
    except ValueError as exc:
        out["notes"].append(f"no navigation: {exc}")
    if not log.has("mag"):
        out["notes"].append("no magnetometer stream")
        return out
    m = log.streams["mag"]
    raw = np.column_stack([m["bx_nT"], m["by_nT"], m["bz_nT"]])
    bad = lowpass.saturated(raw)
    out["mag_samples"] = int(raw.shape[0])
    out["saturated"] = int(bad.sum())
    out["mag_gaps"] = [list(g) for g in lowpass.gaps(m["t"]) if g[1] - g[0] > 1.0]
    cal = calibration
    if cal is None:
        try:
            cal = magcal.calibrate_log(log, reference=reference, nav=nav, spans=spans)
        except ValueError as exc:
            out["notes"].append(f"magnetometer not calibrated ({exc}): raw field used, heading-dependent errors remain")
            cal = magcal.identity(note=str(exc))
    out["calibration"] = cal
    filt = lowpass.lowpass(m["t"], raw, exclude=bad)
    tot = np.linalg.norm(cal.apply(filt), axis=1)
    out["mag_t"] = m["t"]
    out["b_total"] = tot
    return out


# ----------------------------------------------------------------------------- the run

def process(run_dir, out_dir, *, radius_m=None, far_lengths=2.5, predict_depths=None, calibration=None,
            jobs=None, plots=True, stream=None) -> dict:
    run = read_rundir(run_dir, lazy=True)
    plan = run.plan
    ship = smooth_ship(run.ship)
    names = list(run.vehicles)
    prog = Progress("process", len(names) + 3, stream=stream or sys.stderr)
    jobs = jobs or min(2, os.cpu_count() or 1)
    results: dict[str, dict] = {}
    args = [(run.vehicle_dirs[n], run.reference, _cal_spans(plan, n), (calibration or {}).get(n)) for n in names]

    def collect(i, r):
        if "error" in r:
            raise UserError(r["error"])
        results[r["vehicle"]] = r
        prog.update(i + 1, r["vehicle"])

    if jobs > 1 and len(names) > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, len(names))) as ex:
            for i, r in enumerate(ex.map(vehicle_job, *zip(*args))):
                collect(i, r)
    else:
        for i, a in enumerate(args):
            collect(i, vehicle_job(*a))
    survey = plan.survey or {}
    pos_tol = float(survey.get("position_tolerance_m", 1.0))
    depth_tol = float(survey.get("depth_tolerance_m", 1.0))
    radius = float(radius_m or pos_tol)
    length = float(plan.ship.get("length_m", 0) or 0) or 100.0
    draft = float(plan.ship.get("draft_m", 0) or 0) or 4.0
    far_m = far_lengths * length
    field_ned = geomag.earth_field_ned(plan.origin.lat, plan.origin.lon, plan.epoch)
    headings = {p.index: p.heading_deg for p in plan.passes}
    # samples per pass
    per_pass: dict[int, list[signature.PassSamples]] = {p.index: [] for p in plan.passes}
    ambient_report = []
    for name, r in results.items():
        if "b_total" not in r or "nav" not in r:
            continue
        nav = r["nav"]
        for p, (t0, t1, lane) in signature.pass_windows(plan, name).items():
            if p not in per_pass:
                continue
            t = r["mag_t"]
            sel = (t >= t0) & (t <= t1) & (t >= nav["t"][0]) & (t <= nav["t"][-1]) \
                & (t >= ship.t[0]) & (t <= ship.t[-1]) & np.isfinite(r["b_total"])
            if sel.sum() < 10:
                ambient_report.append({"pass": p, "vehicle": name, "method": "no samples in the pass window"})
                continue
            ts = t[sel]
            n = np.interp(ts, nav["t"], nav["north_m"])
            e = np.interp(ts, nav["t"], nav["east_m"])
            d = np.interp(ts, nav["t"], nav["depth_m"])
            x, y, _ = signature.ship_frame(ts, n, e, ship)
            far = np.sqrt(x * x + y * y) >= far_m
            if far.sum() < 5:  # a short run-in: take the farthest tenth instead, and say so
                dist = np.hypot(x, y)
                far = dist >= np.quantile(dist, 0.9)
                far &= dist > 1.5 * length
            amb, info = signature.ambient_fit(ts, r["b_total"][sel], far, run.reference)
            anomaly = r["b_total"][sel] - amb
            per_pass[p].append(signature.PassSamples(p, headings[p], name, lane, ts, x, y, d, r["b_total"][sel],
                                                     anomaly, far, info))
            ambient_report.append({"pass": p, "vehicle": name, **info})
    prog.update(len(names) + 1, "grid")
    rows = []
    models = {}
    for p in plan.passes:
        samples = per_pass.get(p.index, [])
        grid = [g for g in plan.grid if g.pass_index == p.index]
        if not samples or not grid:
            continue
        gx = np.array([g.x for g in grid])
        near = max(np.abs(gx).max() + 0.5 * length, length)
        field_nT = float(np.linalg.norm(field_ned))
        if run.reference is not None:
            field_nT = float(np.median(run.reference[1]))
        model = None
        try:
            gd = np.array([g.depth for g in grid])
            model = signature.fit_pass_model(samples, field_ned, p.heading_deg, field_nT, length, draft / 2, near,
                                             (gd.min() - 2 * depth_tol, gd.max() + 2 * depth_tol))
        except np.linalg.LinAlgError:
            model = None
        if model is not None:
            models[p.index] = model
        rows += signature.grid_pass(samples, grid, radius_m=radius, position_tolerance_m=pos_tol,
                                    depth_tolerance_m=depth_tol, model=model)
    prog.update(len(names) + 2, "write")
    measured = [r for r in rows if r["n_samples"] > 0]
    within = sum(r["within_tolerance"] for r in rows)
    coverage = within / len(plan.grid) if plan.grid else 0.0
    comparison = signature.compare_headings(measured, headings)
    survey_depth = float(survey.get("depth_m", np.median([g.depth for g in plan.grid]) if plan.grid else 10.0))
    depths = predict_depths if predict_depths is not None else [round(1.5 * survey_depth, 1), round(2 * survey_depth, 1)]
    report = _report(run, results, ambient_report, rows, coverage, radius, far_m, models)
    lines = _summary_lines(run, results, rows, coverage, report)
    with staged_output(out_dir) as stage:
        write_csv(stage / "signature.csv", {
            "pass": np.array([r["pass"] for r in measured], int),
            "heading_deg": np.array([headings[r["pass"]] for r in measured], float),
            "lane": np.array([r["lane"] for r in measured], int),
            "x": np.array([r["x"] for r in measured], float), "y": np.array([r["y"] for r in measured], float),
            "depth": np.array([r["depth"] for r in measured], float),
            "b_total_nT": np.array([r["b_total_nT"] for r in measured], float),
            "b_anomaly_nT": np.array([r["b_anomaly_nT"] for r in measured], float),
            "n_samples": np.array([r["n_samples"] for r in measured], int),
            "vehicle": np.array([r["vehicle"] for r in measured], object),
            "b_anomaly_local_nT": np.array([r["b_anomaly_local_nT"] for r in measured], float),
            "nearest_m": np.array([r["nearest_m"] for r in measured], float),
            "depth_offset_m": np.array([r["depth_offset_m"] for r in measured], float),
            "within_tolerance": np.array([int(r["within_tolerance"]) for r in measured], int)},
            comment=f"support radius {radius:g} m (biweight local linear fit, dipole-model reduction to the grid "
                    f"point); ambient from samples beyond {far_m:g} m; coverage {coverage:.3f}")
        cal_doc = {n: r["calibration"].to_json() for n, r in results.items() if "calibration" in r}
        (stage / "calibration.json").write_text(json.dumps(_clean(cal_doc), indent=1) + "\n")
        (stage / "nav").mkdir()
        for n, r in results.items():
            if "nav" in r:
                write_csv(stage / "nav" / f"{n}.csv", r["nav"])
        if comparison:
            write_csv(stage / "headings.csv", {k: np.array([c[k] for c in comparison], float) for k in comparison[0]},
                      comment="(N+S)/2: permanent + vertical induced; (N-S)/2: longitudinal induced; "
                              "(E-W)/2: transverse induced (approximate)")
        for dpt in depths:
            pred = _predict(plan, models, headings, dpt)
            if pred:
                write_csv(stage / f"predicted_{dpt:g}m.csv", {k: np.array([q[k] for q in pred]) for k in pred[0]},
                          comment=f"multi-dipole model prediction at {dpt:g} m depth")
        (stage / "dipoles.json").write_text(json.dumps(_clean({str(p): m.to_json() for p, m in models.items()}), indent=1))
        (stage / "report.json").write_text(json.dumps(_clean(report), indent=1) + "\n")
        if plots:
            signature.plot_maps(stage, measured, headings, length)
            if comparison:
                signature.plot_comparison(stage, comparison)
    prog.update(len(names) + 3, "done")
    prog.close()
    maps = sorted(p.name for p in Path(out_dir).glob("map_*.png"))
    lines.append(f"wrote {out_dir}/signature.csv ({len(measured)} grid points)"
                 + (f"; signature maps: {', '.join(str(Path(out_dir) / m) for m in maps)}" if maps else ""))
    return {"lines": lines, "report": report, "rows": rows, "coverage": coverage, "results": results}


def smooth_ship(track, window_s: float = 40.0):
    """The ship's recorded track with its GPS noise averaged down (a quadratic over 40 s follows
    its turns): half a metre of noise would otherwise go straight into every sample's x, y."""
    from fleetplan.track import LocalTrack

    if len(track.t) < 5:
        return track
    h = np.degrees(np.unwrap(np.radians(track.heading_deg)))
    return LocalTrack(t=track.t, north=lowpass.smooth_positions(track.t, track.north, window_s),
                      east=lowpass.smooth_positions(track.t, track.east, window_s),
                      heading_deg=np.mod(lowpass.smooth_positions(track.t, h, window_s), 360.0))


def _predict(plan, models, headings, depth):
    out = []
    for p, m in models.items():
        grid = [g for g in plan.grid if g.pass_index == p]
        if not grid:
            continue
        pts = np.array([[g.x, g.y, depth] for g in grid])
        a = m.anomaly(pts)
        for g, v in zip(grid, a):
            out.append({"pass": p, "heading_deg": headings[p], "lane": g.lane, "x": g.x, "y": g.y, "depth": depth,
                        "b_anomaly_nT": float(v)})
    return out


def _report(run: RunDir, results, ambient_report, rows, coverage, radius, far_m, models):
    veh = {}
    for n, r in results.items():
        nr = r.get("nav_report", {})
        veh[n] = {"missing_streams": nr.get("missing_streams", []), "gaps": nr.get("gaps", {}),
                  "nav_model": nr.get("model"), "nav_mode": nr.get("mode", "ranges + sensors"),
                  "ranges": nr.get("ranges"), "estimates": nr.get("estimates"),
                  "declination_deg": nr.get("declination_deg"), "declination_source": nr.get("declination_source"),
                  "mag_samples": r.get("mag_samples", 0), "saturated_samples": r.get("saturated", 0),
                  "mag_gaps": r.get("mag_gaps", []), "notes": r.get("notes", [])}
    cals = {n: r["calibration"] for n, r in results.items() if "calibration" in r}
    grid_total = len(run.plan.grid)
    return {"format": "fleetplan.process/1", "run": str(run.path), "notes": list(run.notes),
            "reference_magnetometer": run.reference is not None,
            "coverage": coverage, "grid_points": grid_total,
            "measured_points": sum(1 for r in rows if r["n_samples"] > 0),
            "within_tolerance": sum(1 for r in rows if r["within_tolerance"]),
            "support_radius_m": radius, "ambient_far_m": far_m,
            "vehicles": veh, "calibration": magcal.compare(cals), "ambient": ambient_report,
            "dipole_fit_rms_nT": {str(p): m.rms_nT for p, m in models.items()}}


def _summary_lines(run, results, rows, coverage, report):
    lines = []
    for n, v in report["vehicles"].items():
        bits = []
        if v["missing_streams"]:
            bits.append("missing " + ",".join(v["missing_streams"]))
        if v["gaps"]:
            bits.append("gaps in " + ",".join(f"{k}({len(g)})" for k, g in v["gaps"].items()))
        if v["saturated_samples"]:
            bits.append(f"{v['saturated_samples']} saturated mag samples left out")
        if v.get("ranges"):
            bits.append(f"{v['ranges']['rejected']}/{v['ranges']['count']} ranges rejected")
        bits += v["notes"]
        lines.append(f"{n}: {v['nav_model']} nav; " + ("; ".join(bits) if bits else "all streams complete"))
    for c in report["calibration"]:
        lines.append(f"{c['vehicle']}: calibration residual {c['residual_nT']:.1f} nT, swing {c['swing_nT']:.1f} nT "
                     f"(raw {c['raw_swing_nT']:.0f} nT; 10-deg bin means with noise {c.get('swing_binned_nT', float('nan')):.1f} nT)")
    lines.append(f"coverage {coverage:.1%} of {report['grid_points']} grid points within tolerance")
    return lines


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o
