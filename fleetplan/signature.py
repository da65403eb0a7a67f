"""The ship's signature from a run: samples in the ship frame, ambient removed, gridded per pass.

For each pass and vehicle: the calibrated, lowpassed total field of every good sample; its
position in the ship frame from the smoothed AUV position and the ship's *recorded* track at
the sample's time; the ambient field measured on the same pass away from the ship (samples
beyond `far_lengths` ship lengths), following the run's reference magnetometer's slow drift when
there is one (else a linear trend in time through the far samples before and after the ship);
the anomaly = total - ambient.

Gridding (per pass, on the plan's grid points, in 2-D x/y of the ship frame): a weighted local
linear fit (biweight kernel, support radius `radius_m`, default the position tolerance) of the
samples around each grid point, evaluated at the grid point. Before averaging, each sample is
moved to the grid point with the pass's multi-dipole model (value + M(grid) - M(sample)), which
removes the bias of samples off the lane or off depth by tens of centimetres; the uncorrected
estimate is kept as `b_anomaly_local_nT`. A grid point is "within tolerance" when the nearest
sample lies within the position tolerance horizontally and the depth tolerance vertically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from fleetplan import dipoles
from fleetplan.plan import Plan
from fleetplan.track import LocalTrack


@dataclass(frozen=True, eq=False)
class PassSamples:
    pass_index: int
    heading_deg: float
    vehicle: str
    lane: int | None
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    depth: np.ndarray
    b_total: np.ndarray
    b_anomaly: np.ndarray
    far: np.ndarray
    ambient: dict = field(default_factory=dict)


def ship_frame(t, north, east, ship: LocalTrack) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x fwd, y stbd) of points relative to the ship's recorded reference point, and its heading."""
    sn, se, sh = ship.at(t)
    h = np.radians(sh)
    dn, de = np.asarray(north) - sn, np.asarray(east) - se
    return dn * np.cos(h) + de * np.sin(h), -dn * np.sin(h) + de * np.cos(h), sh


def pass_windows(plan: Plan, vehicle: str, margin_s: float = 120.0) -> dict[int, tuple[float, float, int | None]]:
    """(t0, t1, lane) of each pass a vehicle flies, from its run_in/measure/run_out legs.

    Widened by `margin_s` (vehicles are seconds early or late) but never into another pass.
    """
    try:
        wps = plan.vehicle(vehicle).waypoints
    except KeyError:
        return {}
    spans: dict[int, list] = {}
    for i, w in enumerate(wps):
        if w.pass_index is None or w.leg not in ("run_in", "measure", "run_out"):
            continue
        t_end = wps[i + 1].t if i + 1 < len(wps) else w.t
        s = spans.setdefault(w.pass_index, [w.t, t_end, w.lane])
        s[0], s[1] = min(s[0], w.t), max(s[1], t_end)
        if s[2] is None:
            s[2] = w.lane
    order = sorted(spans.items(), key=lambda kv: kv[1][0])
    out = {}
    for j, (p, (a, b, lane)) in enumerate(order):
        lo = a - margin_s
        hi = b + margin_s
        if j > 0:
            lo = max(lo, 0.5 * (order[j - 1][1][1] + a))
        if j + 1 < len(order):
            hi = min(hi, 0.5 * (b + order[j + 1][1][0]))
        out[p] = (lo, hi, lane)
    return out


def ambient_fit(t, b_total, far, reference: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, dict]:
    """Ambient field at each sample from the far samples of the same pass; (values, description)."""
    t = np.asarray(t, float)
    f = np.flatnonzero(far)
    info: dict = {"far_samples": int(f.size)}
    if f.size < 5:
        info["method"] = "none: no samples far from the ship"
        return np.full(t.size, np.nan), info
    if reference is not None and len(reference[0]) > 1:
        ref = np.interp(t, reference[0], reference[1])
        d = b_total[f] - ref[f]
        d = d[_robust(d)]
        off = float(np.median(d))
        info.update(method="reference magnetometer + offset", offset_nT=off, std_nT=float(np.std(d)))
        return ref + off, info
    tm = float(np.median(t[f]))
    y = b_total[f]
    keep = _robust(y)
    before = (t[f] < tm - 1).sum()
    after = (t[f] > tm + 1).sum()
    tf = t[f][keep] - tm
    if before > 5 and after > 5 and np.ptp(tf) > 10:
        c = np.polyfit(tf, y[keep], 1)
        res = y[keep] - np.polyval(c, tf)
        info.update(method="linear trend through far samples", drift_nT_per_h=float(c[0] * 3600), std_nT=float(np.std(res)))
        return np.polyval(c, t - tm), info
    med = float(np.median(y[keep]))
    info.update(method="median of far samples", std_nT=float(np.std(y[keep])))
    return np.full(t.size, med), info


def _robust(v, k=4.0):
    v = np.asarray(v, float)
    med = np.median(v)
    mad = 1.4826 * np.median(np.abs(v - med)) + 1e-9
    return np.abs(v - med) <= k * mad


def grid_pass(samples: list[PassSamples], grid, *, radius_m: float, position_tolerance_m: float,
              depth_tolerance_m: float, model: dipoles.DipoleModel | None,
              depth_window_m: float | None = None) -> list[dict]:
    """One row per grid point of the pass (with n_samples = 0 where none lie within the radius)."""
    if not samples:
        return []
    x = np.concatenate([s.x for s in samples])
    y = np.concatenate([s.y for s in samples])
    d = np.concatenate([s.depth for s in samples])
    a = np.concatenate([s.b_anomaly for s in samples])
    tot = np.concatenate([s.b_total for s in samples])
    ok = np.isfinite(a)
    x, y, d, a, tot = x[ok], y[ok], d[ok], a[ok], tot[ok]
    rows = []
    if x.size == 0:
        return rows
    depth_window_m = 2.0 * depth_tolerance_m if depth_window_m is None else depth_window_m
    tree = cKDTree(np.column_stack([x, y]))
    gp = np.array([[g.x, g.y, g.depth] for g in grid])
    corr_g = model.anomaly(gp) if model is not None else np.zeros(len(grid))
    for gi, g in enumerate(grid):
        idx = np.array(tree.query_ball_point([g.x, g.y], radius_m), int)
        # a sample far off the grid point's depth (a vehicle surfacing, diving) is not a
        # measurement of it, however close it lies in plan view
        if idx.size:
            idx = idx[np.abs(d[idx] - g.depth) <= depth_window_m]
        nearest_h = float(np.min(np.hypot(x[idx] - g.x, y[idx] - g.y))) if idx.size else float("inf")
        row = {"pass": g.pass_index, "lane": g.lane, "vehicle": g.vehicle, "x": g.x, "y": g.y, "depth": g.depth,
               "n_samples": int(idx.size), "nearest_m": nearest_h}
        if idx.size == 0:
            row.update(b_total_nT=np.nan, b_anomaly_nT=np.nan, b_anomaly_local_nT=np.nan,
                       depth_offset_m=np.nan, within_tolerance=False)
            rows.append(row)
            continue
        dx, dy = x[idx] - g.x, y[idx] - g.y
        w = (1 - np.minimum((dx * dx + dy * dy) / radius_m ** 2, 1.0)) ** 2 + 1e-6
        local = _local_linear(dx, dy, a[idx], w, radius_m)
        if model is not None:
            ps = np.column_stack([x[idx], y[idx], d[idx]])
            moved = a[idx] + (corr_g[gi] - model.anomaly(ps))
            value = _local_linear(dx, dy, moved, w, radius_m)
        else:
            value = local
        near = int(np.argmin(dx * dx + dy * dy))
        dz = float(np.average(d[idx], weights=w) - g.depth)
        amb = float(np.average(tot[idx] - a[idx], weights=w))
        row.update(b_total_nT=value + amb, b_anomaly_nT=value, b_anomaly_local_nT=local, depth_offset_m=dz,
                   within_tolerance=bool(nearest_h <= position_tolerance_m
                                         and abs(d[idx][near] - g.depth) <= depth_tolerance_m))
        rows.append(row)
    return rows


def _local_linear(dx, dy, v, w, radius):
    """Weighted local linear fit evaluated at the centre (a weighted mean when it cannot tilt).

    Samples from one track lie on a line, often not parallel to x (a vehicle crabbing across its
    lane): the fit then tilts only along that line's direction, and gives the value at the
    line's point nearest the centre; no gradient across a single track is invented.
    """
    wn = w / w.sum()
    P = np.column_stack([dx, dy])
    m = wn @ P
    C = (P - m).T @ ((P - m) * wn[:, None])
    evals, evecs = np.linalg.eigh(C)
    cols = [np.ones_like(dx)]
    for lam, vec in zip(evals[::-1], evecs.T[::-1]):
        if math.sqrt(max(lam, 0.0)) > 0.1 * radius:
            cols.append(P @ vec)
    if len(cols) == 1 or v.size < len(cols) + 2:
        return float(np.average(v, weights=w))
    A = np.column_stack(cols) * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(A, v * np.sqrt(w), rcond=None)
    # with one direction, P @ u = 0 is the track's point abeam of the centre
    return float(coef[0])


def heading_name(h: float) -> str | None:
    for name, c in (("N", 0.0), ("E", 90.0), ("S", 180.0), ("W", 270.0)):
        if abs((h - c + 180) % 360 - 180) <= 30:
            return name
    return None


def compare_headings(rows: list[dict], headings: dict[int, float], match_m: float = 0.5) -> list[dict]:
    """Per grid location: the anomaly on each cardinal heading and the N/S, E/W half sums/differences.

    With the ship's permanent magnetisation fixed in the ship frame and its longitudinal induced
    part reversing between north and south, (N+S)/2 keeps the permanent (and vertical induced)
    part and (N-S)/2 the longitudinal induced one; (E-W)/2 isolates the transverse induced part.
    Approximate: the projection on the Earth field's direction changes with heading too.
    """
    by: dict[str, list[dict]] = {}
    for r in rows:
        name = heading_name(headings[r["pass"]])
        if name and np.isfinite(r["b_anomaly_nT"]):
            by.setdefault(name, []).append(r)
    if not by:
        return []
    locs: list[list] = []
    for name, rs in by.items():
        for r in rs:
            for L in locs:
                if abs(L[0] - r["x"]) <= match_m and abs(L[1] - r["y"]) <= match_m and abs(L[2] - r["depth"]) <= match_m:
                    L[3].setdefault(name, []).append(r["b_anomaly_nT"])
                    break
            else:
                locs.append([r["x"], r["y"], r["depth"], {name: [r["b_anomaly_nT"]]}])
    # only the headings flown, and only locations measured on all of them (no holes in the file)
    names = [n for n in ("N", "S", "E", "W") if n in by]
    pairs = [(a, b) for a, b in (("N", "S"), ("E", "W")) if a in by and b in by]
    out = []
    for x, y, d, vals in sorted(locs, key=lambda L: (L[1], L[0])):
        if any(n not in vals for n in names):
            continue
        row = {"x": x, "y": y, "depth": d}
        for name in names:
            row[f"b_{name}_nT"] = float(np.mean(vals[name]))
        for a, b in pairs:
            key = (a + b).lower()
            row[f"{key}_half_sum_nT"] = 0.5 * (row[f"b_{a}_nT"] + row[f"b_{b}_nT"])
            row[f"{key}_half_diff_nT"] = 0.5 * (row[f"b_{a}_nT"] - row[f"b_{b}_nT"])
        out.append(row)
    return out


def fit_pass_model(samples: list[PassSamples], field_ned: np.ndarray, heading_deg: float, field_nT: float,
                   ship_length_m: float, dipole_depth_m: float, near_m: float,
                   depth_range: tuple[float, float] = (-np.inf, np.inf)) -> dipoles.DipoleModel | None:
    """Multi-dipole model of one pass from its samples near the ship (within `depth_range`)."""
    pts, vals = [], []
    for s in samples:
        sel = np.isfinite(s.b_anomaly) & (np.abs(s.x) <= near_m) & (np.abs(s.y) <= near_m)
        sel &= (s.depth >= depth_range[0]) & (s.depth <= depth_range[1])
        pts.append(np.column_stack([s.x[sel], s.y[sel], s.depth[sel]]))
        vals.append(s.b_anomaly[sel])
    if not pts:
        return None
    p = np.concatenate(pts)
    v = np.concatenate(vals)
    if p.shape[0] < 30:
        return None
    # centre the keel line on where the anomaly is
    w = np.abs(v)
    cx = float(np.sum(p[:, 0] * w) / max(w.sum(), 1e-9))
    pos = dipoles.keel_line(ship_length_m, dipole_depth_m, centre_x=cx)
    return dipoles.fit(p, v, dipoles.earth_dir_ship(field_ned, heading_deg), field_nT, pos)


# ----------------------------------------------------------------------------- pictures

def plot_maps(out_dir, rows: list[dict], headings: dict[int, float], ship_length_m: float) -> list[str]:
    """One PNG per heading: the anomaly on the grid in the ship frame (bow up)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    by: dict[float, list[dict]] = {}
    for r in rows:
        if np.isfinite(r["b_anomaly_nT"]):
            by.setdefault(round(headings[r["pass"]] % 360.0, 1), []).append(r)
    for h, rs in sorted(by.items()):
        x = np.array([r["x"] for r in rs])
        y = np.array([r["y"] for r in rs])
        v = np.array([r["b_anomaly_nT"] for r in rs])
        lim = float(np.nanmax(np.abs(v))) or 1.0
        fig, ax = plt.subplots(figsize=(5, 7))
        sc = ax.scatter(y, x, c=v, cmap="RdBu_r", vmin=-lim, vmax=lim, marker="s", s=30)
        ax.plot([0, 0], [-ship_length_m / 2, ship_length_m / 2], "k-", lw=3, alpha=0.3, label="keel (nominal)")
        ax.set_xlabel("y, m to starboard")
        ax.set_ylabel("x, m toward the bow")
        ax.set_title(f"total-field anomaly, ship heading {h:g} deg")
        ax.set_aspect("equal")
        fig.colorbar(sc, ax=ax, label="nT")
        name = f"map_{int(round(h)) % 360:03d}.png"
        fig.savefig(Path(out_dir) / name, dpi=100, bbox_inches="tight")
        plt.close(fig)
        written.append(name)
    return written


def plot_comparison(out_dir, comparison: list[dict]) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [("ns_half_sum_nT", "(N+S)/2: permanent + vertical induced"),
            ("ns_half_diff_nT", "(N-S)/2: longitudinal induced"),
            ("ew_half_sum_nT", "(E+W)/2"), ("ew_half_diff_nT", "(E-W)/2: transverse induced")]
    keys = [kt for kt in keys if kt[0] in comparison[0]]
    if not keys:
        return ""
    x = np.array([c["x"] for c in comparison])
    y = np.array([c["y"] for c in comparison])
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 6), sharey=True, squeeze=False)
    axes = axes[0]
    for ax, (k, title) in zip(axes, keys):
        v = np.array([c[k] for c in comparison], float)
        ok = np.isfinite(v)
        if ok.any():
            lim = float(np.max(np.abs(v[ok]))) or 1.0
            sc = ax.scatter(y[ok], x[ok], c=v[ok], cmap="RdBu_r", vmin=-lim, vmax=lim, marker="s", s=25)
            fig.colorbar(sc, ax=ax, label="nT")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("y, m")
    axes[0].set_ylabel("x, m toward the bow")
    name = "headings.png"
    fig.savefig(Path(out_dir) / name, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return name
