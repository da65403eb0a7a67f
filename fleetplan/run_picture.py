"""The dry run's picture: planned vs true vs estimated tracks, and the grid coloured by coverage.

Left: the map (east, north) with each vehicle's planned track, true track (the simulator's) and
on-board estimate, the ship's true track. Right: one panel per pass in the ship frame, every grid
point coloured by its lateral error at the crossing (green within tolerance, red outside or
missed). matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def draw_run(result, summary: dict, path: str | Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fleetplan.run_summary import grid_metrics

    plan, world = result.plan, result.world
    truth = {n: world.stream(n, "truth") for n in result.agents}
    nav = {n: a.nav_table() for n, a in result.agents.items()}
    ship = world.ship_table(true=True) if world.ship is not None else None
    points = grid_metrics(plan, truth, ship)["points"] if plan.grid and ship else []
    passes = sorted({p[0] for p in points})
    ncol = 1 + max(1, (len(passes) + 1) // 2) if passes else 1
    fig = plt.figure(figsize=(6 + 3.2 * (ncol - 1), 6), dpi=110)
    gs = fig.add_gridspec(2, ncol, width_ratios=[2.2] + [1] * (ncol - 1))
    ax = fig.add_subplot(gs[:, 0])
    colours = plt.get_cmap("tab10")
    for i, vp in enumerate(plan.vehicles):
        c = colours(i % 10)
        a = vp.arrays()
        ax.plot(a["east"], a["north"], ":", color=c, lw=0.8, label="planned" if i == 0 else None)
        tr = truth.get(vp.name) or {}
        if len(tr.get("t", ())):
            ax.plot(tr["east_m"], tr["north_m"], "-", color=c, lw=0.9, label="true" if i == 0 else None)
        nv = nav.get(vp.name) or {}
        if len(nv.get("t", ())):
            ax.plot(nv["east_m"], nv["north_m"], "--", color=c, lw=0.6, alpha=0.8,
                    label="on-board estimate" if i == 0 else None)
    if ship and len(ship.get("t", ())):
        ax.plot(ship["east_m"], ship["north_m"], "-", color="0.3", lw=1.6, alpha=0.5, label="ship (true)")
    for b in getattr(world, "beacons", []):
        if b.ship_index is None:
            ax.plot(b.east_m, b.north_m, "k^", ms=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ne, ct = summary.get("nav_error_m", {}), summary.get("cross_track_m", {})
    cov = summary.get("coverage")
    title = f"dry run, seed {summary.get('seed', '')}: nav error mean {ne.get('mean')} m, " \
            f"cross-track mean {ct.get('mean')} m"
    if cov is not None:
        title += f", coverage {100 * cov:.1f}%"
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7, loc="best")
    tol = summary.get("position_tolerance_m", 1.0)
    for k, pas in enumerate(passes):
        sub = fig.add_subplot(gs[k % 2, 1 + k // 2])
        pts = [p for p in points if p[0] == pas]
        x = np.array([p[2] for p in pts])
        y = np.array([p[3] for p in pts])
        dy = np.array([p[5] for p in pts])
        ok = np.array([p[7] for p in pts])
        err = np.where(np.isfinite(dy), np.abs(dy), 2 * tol)
        sc = sub.scatter(y, x, c=np.clip(err, 0, 2 * tol), cmap="RdYlGn_r", vmin=0, vmax=2 * tol, s=4)
        sub.scatter(y[~ok], x[~ok], facecolors="none", edgecolors="r", s=12, lw=0.5)
        heading = next((p.heading_deg for p in plan.passes if p.index == pas), None)
        sub.set_title(f"pass {pas} ({heading:.0f}°): {100 * ok.mean():.1f}% covered" if heading is not None
                      else f"pass {pas}", fontsize=8)
        sub.set_xlabel("ship y (m, starboard)", fontsize=7)
        sub.set_ylabel("ship x (m, bow)", fontsize=7)
        sub.tick_params(labelsize=6)
        if k == len(passes) - 1:
            fig.colorbar(sc, ax=sub, label="|lateral error| (m)", shrink=0.8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
