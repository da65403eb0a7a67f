"""A dry run's `summary.json`: how well the plan was flown, judged on the simulator's truth.

Pure functions of data: the plan, each vehicle's true track (truth.csv) and on-board estimate
(nav.csv), and the ship's true track.

- `coverage`: the fraction of grid points whose TRUE measured position was within tolerance.
  A grid point (pass, lane, vehicle, x, y, depth) in the ship frame is measured where the
  vehicle's true track, carried into the true ship frame, crosses the grid point's x (the
  crossing nearest the point's planned time); it is covered when there |y - y_grid| is within
  the position tolerance and |depth - depth_grid| within the depth tolerance (the plan's
  `survey.position_tolerance_m`, `depth_tolerance_m`; 1 m each by default).
- `cross_track_m`: the distance of the true track from its lane on the measure legs: in the
  ship frame, |y - y_lane(x)| over the samples whose x lies within the grid's extent on that
  pass. For a plan without a grid (a navigation course) it is the distance from the planned
  polyline of the `measure` legs, over the samples flown between their planned start and the
  vehicle's completion.
- `nav_error_m`: horizontal distance of the on-board estimate from the truth at the estimate's
  own times, once the filter has a fix.
- `depth_error_m` on the measure legs, and `depth_excursions` (samples and seconds beyond the
  depth tolerance).
Each of these is {mean, p95, max, n}, per vehicle and overall.
"""

from __future__ import annotations

import math

import numpy as np

from fleetplan.plan import Plan


def stats(values) -> dict:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {"mean": None, "p95": None, "max": None, "n": 0}
    return {"mean": round(float(v.mean()), 4), "p95": round(float(np.percentile(v, 95)), 4),
            "max": round(float(v.max()), 4), "n": int(len(v))}


def tolerances(plan: Plan) -> tuple[float, float]:
    s = plan.survey.get("survey", {}) if isinstance(plan.survey, dict) else {}
    s = s if isinstance(s, dict) else {}
    return float(s.get("position_tolerance_m", 1.0)), float(s.get("depth_tolerance_m", 1.0))


def to_ship_frame(ship: dict, t: np.ndarray, north: np.ndarray, east: np.ndarray):
    """(x to the bow, y to starboard) of points in the ship's frame at times t."""
    h = np.unwrap(np.radians(np.asarray(ship["heading_deg"], float)))
    hs = np.interp(t, ship["t"], h)
    dn = north - np.interp(t, ship["t"], ship["north_m"])
    de = east - np.interp(t, ship["t"], ship["east_m"])
    c, s = np.cos(hs), np.sin(hs)
    return dn * c + de * s, -dn * s + de * c


def nav_errors(nav: dict, truth: dict) -> np.ndarray:
    if not nav or not truth or not len(nav.get("t", ())) or not len(truth.get("t", ())):
        return np.zeros(0)
    t = np.asarray(nav["t"], float)
    sel = (t >= truth["t"][0]) & (t <= truth["t"][-1])
    if "fixed" in nav:
        sel &= np.asarray(nav["fixed"], float) > 0.5
    t = t[sel]
    return np.hypot(np.asarray(nav["north_m"], float)[sel] - np.interp(t, truth["t"], truth["north_m"]),
                    np.asarray(nav["east_m"], float)[sel] - np.interp(t, truth["t"], truth["east_m"]))


def grid_crossings(points: np.ndarray, t_s: np.ndarray, x_s: np.ndarray, y_s: np.ndarray,
                   d_s: np.ndarray, window_s: float = 60.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For grid points (rows x, t) of one vehicle on one pass: where the track (t_s, x_s, y_s,
    d_s in the ship frame) crosses each x: (found, y, depth) at the crossing nearest each
    point's planned time within `window_s`."""
    gx, gt = points[:, 0], points[:, 1]
    n = len(gx)
    found = np.zeros(n, bool)
    y = np.full(n, np.nan)
    d = np.full(n, np.nan)
    if len(t_s) < 2:
        return found, y, d
    s = np.sign(x_s[None, :] - gx[:, None])                     # (G, S)
    cross = (s[:, :-1] * s[:, 1:] <= 0) & (s[:, :-1] != s[:, 1:])
    cross &= np.abs(t_s[None, :-1] - gt[:, None]) <= window_s
    if not cross.any():
        return found, y, d
    # among the crossings of each point, the one nearest its planned time
    dt = np.where(cross, np.abs(t_s[None, :-1] - gt[:, None]), np.inf)
    k = np.argmin(dt, axis=1)
    found = np.isfinite(dt[np.arange(n), k])
    k = k[found]
    x0, x1 = x_s[k], x_s[k + 1]
    w = np.where(x1 != x0, (gx[found] - x0) / np.where(x1 != x0, x1 - x0, 1.0), 0.0)
    y[found] = y_s[k] + w * (y_s[k + 1] - y_s[k])
    d[found] = d_s[k] + w * (d_s[k + 1] - d_s[k])
    return found, y, d


def _segment_distance(px, py, ax, ay, bx, by) -> np.ndarray:
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    u = np.clip(((px - ax) * dx + (py - ay) * dy) / L2, 0.0, 1.0) if L2 > 0 else np.zeros_like(px)
    return np.hypot(px - (ax + u * dx), py - (ay + u * dy))


def _pass_run(in_extent: np.ndarray, y: np.ndarray, lane_y: np.ndarray) -> np.ndarray:
    """The one run of consecutive samples inside the grid's x extent that is the pass itself.

    Within the window around a pass the vehicle's ship-frame x may also sweep the extent while
    it transits or turns far off the lane (the ship moves, the vehicle doesn't follow it); those
    runs are not track keeping. The pass is the run that keeps closest to the lane.
    """
    idx = np.flatnonzero(in_extent)
    if idx.size == 0:
        return in_extent
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    best = min(runs, key=lambda r: float(np.median(np.abs(y[r] - lane_y[r]))))
    out = np.zeros_like(in_extent)
    out[best] = True
    return out


def grid_metrics(plan: Plan, truth: dict[str, dict], ship: dict) -> dict:
    """Per vehicle: coverage, cross-track and depth on measure spans, per-point results."""
    pos_tol, dep_tol = tolerances(plan)
    by = {}
    for g in plan.grid:
        by.setdefault((g.vehicle, g.pass_index), []).append(g)
    out: dict[str, dict] = {}
    points = []   # per grid point, for the picture: pass, vehicle, x, y, found, dy, dd, covered
    for (name, pas), gs in sorted(by.items()):
        rec = out.setdefault(name, {"n": 0, "covered": 0, "cross": [], "depth": [], "excursion_s": 0.0,
                                    "excursions": 0, "passes": {}})
        tr = truth.get(name)
        g = np.array([[p.x, p.t, p.y, p.depth] for p in gs])
        rec["n"] += len(g)
        if not tr or not len(tr.get("t", ())):
            points += [(pas, name, p.x, p.y, False, math.nan, math.nan, False) for p in gs]
            continue
        t = np.asarray(tr["t"], float)
        win = (t >= g[:, 1].min() - 90.0) & (t <= g[:, 1].max() + 90.0)
        t = t[win]
        xs, ys = to_ship_frame(ship, t, np.asarray(tr["north_m"], float)[win], np.asarray(tr["east_m"], float)[win])
        ds = np.asarray(tr["depth_m"], float)[win]
        found, y, d = grid_crossings(g[:, :2], t, xs, ys, ds)
        dy, dd = y - g[:, 2], d - g[:, 3]
        ok = found & (np.abs(dy) <= pos_tol) & (np.abs(dd) <= dep_tol)
        rec["covered"] += int(ok.sum())
        # the lane over the grid's extent in x (the measure span), from the grid's own y(x)
        order = np.argsort(g[:, 0])
        span = _pass_run((xs >= g[:, 0].min()) & (xs <= g[:, 0].max()), ys,
                         np.interp(xs, g[order, 0], g[order, 2]))
        lane_y = np.interp(xs[span], g[order, 0], g[order, 2])
        lane_d = np.interp(xs[span], g[order, 0], g[order, 3])
        cross = np.abs(ys[span] - lane_y)
        derr = np.abs(ds[span] - lane_d)
        rec["cross"].append(cross)
        rec["depth"].append(derr)
        over = derr > dep_tol
        rec["excursions"] += int(over.sum())
        if len(t) > 1:
            rec["excursion_s"] += float(over.sum() * np.median(np.diff(t)))
        rec["passes"][str(pas)] = {"coverage": round(float(ok.mean()), 4), "points": int(len(g)),
                                   "cross_track_mean_m": round(float(cross.mean()), 4) if len(cross) else None}
        points += [(pas, name, float(p[0]), float(p[2]), bool(f), float(a), float(b), bool(c))
                   for p, f, a, b, c in zip(g, found, dy, dd, ok)]
    return {"vehicles": out, "points": points}


def path_metrics(plan: Plan, truth: dict[str, dict], t_done: dict[str, float] | None = None) -> dict:
    """Cross-track and depth against the planned polyline of the measure legs (no grid)."""
    pos_tol, dep_tol = tolerances(plan)
    out = {}
    for vp in plan.vehicles:
        tr = truth.get(vp.name)
        w = vp.waypoints
        segs = [(w[i], w[i + 1]) for i in range(len(w) - 1) if w[i].leg == "measure"]
        if not tr or not segs or not len(tr.get("t", ())):
            continue
        t = np.asarray(tr["t"], float)
        t1 = (t_done or {}).get(vp.name, segs[-1][1].t + 60.0)
        sel = (t >= segs[0][0].t) & (t <= t1)
        n, e, d = (np.asarray(tr[c], float)[sel] for c in ("north_m", "east_m", "depth_m"))
        dist = np.min([_segment_distance(e, n, a.east, a.north, b.east, b.north) for a, b in segs], axis=0) \
            if sel.any() else np.zeros(0)
        depth_ref = max(a.depth for a, _ in segs)
        derr = np.abs(d - depth_ref)
        out[vp.name] = {"cross": [dist], "depth": [derr], "excursions": int((derr > dep_tol).sum()),
                        "excursion_s": float((derr > dep_tol).sum() * (np.median(np.diff(t)) if len(t) > 1 else 0.0))}
    return {"vehicles": out}


def summarise_tracks(plan: Plan, truth: dict[str, dict], nav: dict[str, dict], ship: dict | None, *,
                     sim_s: float, wall_s: float, t_done: dict[str, float] | None = None,
                     extra: dict | None = None) -> dict:
    """summary.json from the plan and the tracks (see the module doc)."""
    pos_tol, dep_tol = tolerances(plan)
    use_grid = bool(plan.grid) and ship is not None and len(ship.get("t", ())) > 1
    metrics = grid_metrics(plan, truth, ship) if use_grid else path_metrics(plan, truth, t_done)
    per = {}
    all_nav, all_cross, all_depth = [], [], []
    n_pts = n_cov = 0
    exc = exc_s = 0.0
    for vp in plan.vehicles:
        name = vp.name
        ne = nav_errors(nav.get(name, {}), truth.get(name, {}))
        all_nav.append(ne)
        m = metrics["vehicles"].get(name, {})
        cross = np.concatenate(m.get("cross", [np.zeros(0)])) if m.get("cross") else np.zeros(0)
        depth = np.concatenate(m.get("depth", [np.zeros(0)])) if m.get("depth") else np.zeros(0)
        all_cross.append(cross)
        all_depth.append(depth)
        v = {"nav_error_m": stats(ne), "cross_track_m": stats(cross), "depth_error_m": stats(depth),
             "depth_excursions": {"samples": int(m.get("excursions", 0)),
                                  "seconds": round(float(m.get("excursion_s", 0.0)), 2)},
             "cross_track_within_1m": round(float((cross <= 1.0).mean()), 4) if len(cross) else None}
        if use_grid:
            v["coverage"] = round(m["covered"] / m["n"], 4) if m.get("n") else None
            v["grid_points"] = int(m.get("n", 0))
            v["passes"] = m.get("passes", {})
            n_pts += m.get("n", 0)
            n_cov += m.get("covered", 0)
        exc += m.get("excursions", 0)
        exc_s += m.get("excursion_s", 0.0)
        per[name] = v
    cross = np.concatenate(all_cross) if all_cross else np.zeros(0)
    summary = {
        "format": "fleetplan.summary/1",
        "coverage": round(n_cov / n_pts, 4) if n_pts else None,
        "grid_points": n_pts, "grid_points_covered": n_cov,
        "position_tolerance_m": pos_tol, "depth_tolerance_m": dep_tol,
        "nav_error_m": stats(np.concatenate(all_nav) if all_nav else []),
        "cross_track_m": stats(cross),
        "cross_track_within_1m": round(float((cross <= 1.0).mean()), 4) if len(cross) else None,
        "depth_error_m": stats(np.concatenate(all_depth) if all_depth else []),
        "depth_excursions": {"samples": int(exc), "seconds": round(float(exc_s), 2)},
        "sim_s": round(float(sim_s), 3), "wall_s": round(float(wall_s), 3),
        "x_real_time": round(float(sim_s / wall_s), 1) if wall_s > 0 else None,
        "vehicles": per,
    }
    if extra:
        summary.update(extra)
    return summary


def summarise(result) -> dict:
    """summary.json of a `fleetplan.dryrun.DryRunResult`."""
    world = result.world
    truth = {n: world.stream(n, "truth") for n in result.agents}
    nav = {n: a.nav_table() for n, a in result.agents.items()}
    ship = world.ship_table(true=True) if world.ship is not None else None
    t_done = {n: next((t for t, e in a.events if e == "mission complete"), result.t_end)
              for n, a in result.agents.items()}
    extra = {"seed": result.seed, "kind": result.kind, "cpu_s": round(result.cpu_s, 3),
             "x_real_time_cpu": round(result.sim_s / result.cpu_s, 1) if result.cpu_s > 0 else None,
             "t_start": round(result.t_start, 3), "t_end": round(result.t_end, 3),
             "messages": dict(result.messages),
             "missions_complete": sum(1 for a in result.agents.values() if a.done),
             "vehicles_total": len(result.agents),
             "profile_s": {k: round(v, 3) if isinstance(v, float) else v for k, v in result.profile.items()}}
    s = summarise_tracks(result.plan, truth, nav, ship, sim_s=result.sim_s, wall_s=result.wall_s,
                         t_done=t_done, extra=extra)
    for n, a in result.agents.items():
        s["vehicles"][n]["mission_complete"] = bool(a.done)
        s["vehicles"][n]["t_complete"] = round(t_done[n], 2) if a.done else None
        s["vehicles"][n]["filter"] = {k: int(v) for k, v in sorted(a.filter.stats.items())}
        s["vehicles"][n]["helm_errors"] = [e for _, e in a.events if e.startswith("helm error")][:10]
    return s
