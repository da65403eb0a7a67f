"""`plan.png`: the plan at a glance (matplotlib, Agg: no display needed).

Left: the whole survey in local east/north metres about the origin: operating area, keep-out
zones, the ship's track with its direction, each pass's gate and heading, each vehicle's path
in its colour (circle at the start, square at the end). Right: one pass close up at its gate
time, with the ship's outline, the lanes as flown and the grid points.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.patches

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

from fleetplan.exports import geometry  # noqa: E402
from fleetplan.exports.areas import operating_area  # noqa: E402
from fleetplan.exports.palette import vehicle_colours  # noqa: E402
from fleetplan.exports.specfacts import launch_point  # noqa: E402
from fleetplan.geodesy import geodetic_to_ned  # noqa: E402
from fleetplan.plan import Plan  # noqa: E402

FIG_SIZE_IN = (16.0, 8.0)
DPI = 110


def _ring_ne(plan: Plan, ring) -> np.ndarray:
    n, e, _ = geodetic_to_ned([p[0] for p in ring], [p[1] for p in ring], plan.origin)
    return np.column_stack([e, n])   # plot x = east, y = north


def _ship_outline(n: float, e: float, heading_deg: float, length_m: float, beam_m: float) -> np.ndarray:
    """A pointed hull about the ship's reference point, as (east, north) vertices."""
    L, B = length_m, beam_m
    x = np.array([L / 2, L / 2 - B, -L / 2, -L / 2, L / 2 - B])      # ship frame: fwd
    y = np.array([0.0, B / 2, B / 2, -B / 2, -B / 2])                # stbd
    h = math.radians(heading_deg)
    north = n + x * math.cos(h) - y * math.sin(h)
    east = e + x * math.sin(h) + y * math.cos(h)
    return np.column_stack([east, north])


def _fmt_duration(s: float) -> str:
    s = max(0.0, float(s))
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min" if s >= 3600 else f"{s / 60:.1f} min"


def _survey_table(plan: Plan, spec) -> dict | None:
    """The [survey] keys the title shows, from the spec or as plan.json records it."""
    keys = ("lanes", "lane_spacing_m", "depth_m", "extent_m", "sample_spacing_m")
    if spec is not None:
        return {k: getattr(spec.survey, k) for k in keys}
    table = (plan.survey or {}).get("survey") if isinstance(plan.survey, dict) else None
    try:
        return {k: (list(map(float, table[k])) if k == "extent_m" else float(table[k])) for k in keys}
    except (TypeError, KeyError, ValueError):
        return None


def _title(plan: Plan, spec) -> str:
    heads = ", ".join(f"{p.heading_deg:03.0f}°" for p in plan.passes) or "none"
    dirs = sorted({p.direction for p in plan.passes})
    t0 = min((v.waypoints[0].t for v in plan.vehicles if v.waypoints), default=0.0)
    t1 = max((v.waypoints[-1].t for v in plan.vehicles if v.waypoints), default=0.0)
    duration = plan.summary.get("duration_s", t1 - t0)
    parts = [f"{len(plan.vehicles)} AUVs", f"{len(plan.passes)} pass{'es' if len(plan.passes) != 1 else ''} ({heads}; {'/'.join(dirs)})"]
    s = _survey_table(plan, spec)
    if s:
        parts += [f"{int(s['lanes'])} lanes × {s['lane_spacing_m']:g} m", f"depth {s['depth_m']:g} m",
                  f"grid {s['extent_m'][0]:g}…{s['extent_m'][1]:g} m every {s['sample_spacing_m']:g} m"]
    else:
        depths = sorted({round(g.depth, 1) for g in plan.grid})
        if depths:
            parts.append(f"depth {depths[0]:g} m")
    parts += [f"{len(plan.grid)} grid points", f"duration {_fmt_duration(duration)}"]
    return "fleetplan survey plan: " + ", ".join(parts) + \
        f"\nepoch {plan.epoch.strftime('%Y-%m-%d %H:%M:%S UTC')}, origin " \
        f"{plan.origin.lat:.6f}°, {plan.origin.lon:.6f}° (axes: metres east / north of it)"


def _direction_arrows(ax, east, north, colour, every_m: float, **kw) -> None:
    """Small arrowheads along a polyline so the direction of travel reads at a glance."""
    e, n = np.asarray(east, float), np.asarray(north, float)
    if len(e) < 2:
        return
    d = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(e), np.diff(n)))])
    if d[-1] <= 0:
        return
    for s in np.arange(every_m / 2, d[-1], every_m):
        i = min(int(np.searchsorted(d, s)) - 1, len(e) - 2)
        i = max(i, 0)
        f = (s - d[i]) / max(d[i + 1] - d[i], 1e-9)
        pe, pn = e[i] + f * (e[i + 1] - e[i]), n[i] + f * (n[i + 1] - n[i])
        de, dn = e[i + 1] - e[i], n[i + 1] - n[i]
        norm = math.hypot(de, dn) or 1.0
        ax.annotate("", xy=(pe + de / norm * 1e-3 * every_m, pn + dn / norm * 1e-3 * every_m),
                    xytext=(pe, pn), zorder=6,
                    arrowprops=dict(arrowstyle="-|>", fc=colour, ec="black", lw=0.4, **kw))


def _gate_labels(plan: Plan, near_m: float) -> list[tuple[tuple[float, float], list[str]]]:
    clusters: list[tuple[tuple[float, float], list[str]]] = []
    for p in plan.passes:
        n, e, _ = geometry.gate(plan, p.index)
        name = f"P{p.index} {p.heading_deg:03.0f}°"
        for (ce, cn), names in clusters:
            if math.hypot(e - ce, n - cn) <= near_m:
                names.append(name)
                break
        else:
            clusters.append(((e, n), [name]))
    return clusters


def _limits(points: list[np.ndarray], pad: float = 0.08) -> tuple[tuple[float, float], tuple[float, float]]:
    pts = [p for p in points if len(p)]
    if not pts:
        return (-100.0, 100.0), (-100.0, 100.0)
    pts = np.vstack(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = max(float((hi - lo).max()), 20.0)
    c = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2, span * 0.05) * (1 + pad) + span * 0.02
    return (c[0] - half[0], c[0] + half[0]), (c[1] - half[1], c[1] + half[1])


def _quiet_corner(ax) -> str:
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    pts = [line.get_xydata() for line in ax.get_lines() if len(line.get_xydata())]
    if not pts:
        return "upper right"
    xy = np.vstack(pts)
    if len(xy) > 5000:
        xy = xy[:: len(xy) // 5000]
    u = (xy[:, 0] - x0) / max(x1 - x0, 1e-9)
    v = (xy[:, 1] - y0) / max(y1 - y0, 1e-9)
    corners = {"upper right": (u > 0.6) & (v > 0.55), "upper left": (u < 0.4) & (v > 0.55),
               "lower left": (u < 0.4) & (v < 0.45), "lower right": (u > 0.6) & (v < 0.45)}
    return min(corners, key=lambda k: int(np.count_nonzero(corners[k])))


def _fit_box(ax, xlim, ylim) -> None:
    """Equal metres on both axes, filling the panel: widen whichever span is short."""
    box = ax.get_window_extent()
    ratio = box.height / max(box.width, 1.0)
    (x0, x1), (y0, y1) = xlim, ylim
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    w, h = x1 - x0, y1 - y0
    if h / w > ratio:
        w = h / ratio
    else:
        h = w * ratio
    ax.set_xlim(cx - w / 2, cx + w / 2)
    ax.set_ylim(cy - h / 2, cy + h / 2)
    ax.set_aspect("equal", adjustable="box")


def render(plan: Plan, spec, path: Path) -> None:
    colours = vehicle_colours(v.name for v in plan.vehicles)
    area = operating_area(plan, spec)
    fig, (ax, az) = plt.subplots(1, 2, figsize=FIG_SIZE_IN, dpi=DPI,
                                 gridspec_kw={"width_ratios": [1.35, 1.0]})
    fig.suptitle(_title(plan, spec), fontsize=11)

    focus: list[np.ndarray] = []
    if area.polygon:
        ring = _ring_ne(plan, area.polygon)
        ax.add_patch(MplPolygon(ring, closed=True, facecolor="#deebf7", edgecolor="#2b8cbe",
                                lw=1.5, label="operating area", zorder=0))
        focus.append(ring)
    for k, zone in enumerate(area.keep_out):
        ring = _ring_ne(plan, zone)
        ax.add_patch(MplPolygon(ring, closed=True, facecolor="#fcbba1", edgecolor="#d7301f",
                                hatch="///", lw=1.2, label="keep-out" if k == 0 else None, zorder=1))
    tr = plan.ship_track
    for v in plan.vehicles:
        if v.waypoints:
            focus.append(np.array([[w.east, w.north] for w in v.waypoints]))
    for p in plan.passes:
        n, e, _ = geometry.gate(plan, p.index)
        focus.append(np.array([[e, n]]))
    (xlo, xhi), (ylo, yhi) = _limits(focus)
    view = max(xhi - xlo, yhi - ylo)

    ax.plot(tr.east, tr.north, color="#606060", lw=1.4, label="ship track", zorder=2)
    _direction_arrows(ax, tr.east, tr.north, "#606060", every_m=view / 6, mutation_scale=14)
    for p in plan.passes:
        sn, se = geometry.ship_span(plan, p.index)
        if len(sn) >= 2:
            ax.plot(se, sn, color="black", lw=4, alpha=0.35, solid_capstyle="butt", zorder=3,
                    label="measured span" if p.index == plan.passes[0].index else None)
        n, e, h = geometry.gate(plan, p.index)
        arrow = view * 0.08
        ax.annotate("", xy=(e + arrow * math.sin(math.radians(h)), n + arrow * math.cos(math.radians(h))),
                    xytext=(e, n), arrowprops=dict(arrowstyle="-|>", color="black", lw=1.8), zorder=6)
        ax.plot([e], [n], marker="*", ms=13, color="gold", mec="black", zorder=7,
                label="pass gate (ship heading)" if p.index == plan.passes[0].index else None)
    # passes that cross the same range centre share one label instead of overprinting
    for (e, n), names in _gate_labels(plan, view * 0.03):
        ax.annotate(", ".join(names), (e, n), xytext=(8, -14), textcoords="offset points",
                    fontsize=9, weight="bold", zorder=8,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    for v in plan.vehicles:
        if len(v.waypoints) < 2:
            continue
        e = [w.east for w in v.waypoints]
        n = [w.north for w in v.waypoints]
        c = colours[v.name]
        ax.plot(e, n, color=c, lw=1.3, label=v.name, zorder=4)
        ax.plot(e[0], n[0], "o", color=c, ms=5, mec="black", mew=0.5, zorder=5)
        ax.plot(e[-1], n[-1], "s", color=c, ms=5, mec="black", mew=0.5, zorder=5)
    launch = launch_point(plan, spec)
    if launch is not None:
        ln, le, _ = geodetic_to_ned(launch[0], launch[1], plan.origin)
        ax.plot(float(le), float(ln), "^", color="black", ms=9, label="launch", zorder=6)
    limits = {ax: ((xlo, xhi), (ylo, yhi))}
    ax.set_xlabel("east of origin (m)")
    ax.set_ylabel("north of origin (m)")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.annotate("N", xy=(0.04, 0.96), xytext=(0.04, 0.86), xycoords="axes fraction",
                ha="center", va="center", fontsize=12, weight="bold",
                arrowprops=dict(arrowstyle="-|>", color="black", lw=1.5))
    n_v = len(plan.vehicles)
    if n_v <= 12:
        legends = [(ax, dict(fontsize=8, framealpha=0.9))]
    else:
        legends = []
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.08), ncol=min(10, math.ceil(n_v / 3)),
                  fontsize=7, framealpha=0.9)
    ax.set_title("whole survey (○ start, □ end of each vehicle's path)", fontsize=10)

    limits[az], zoom_legend = _zoom_panel(az, plan, spec, colours)
    if zoom_legend:
        legends.append((az, dict(fontsize=8, framealpha=0.9)))
    for a, lim in limits.items():
        if lim is not None:
            a.set_xlim(*lim[0])
            a.set_ylim(*lim[1])
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    for a, lim in limits.items():
        if lim is not None:
            _fit_box(a, *lim)
    for a, kw in legends:
        # matplotlib's loc="best" tests every vertex against every legend spot: seconds for a
        # real plan; the emptiest corner, judged on a sample, is as good and instant
        a.legend(loc=_quiet_corner(a), **kw)
    if limits.get(az) is not None:
        (zx0, zx1), (zy0, zy1) = az.get_xlim(), az.get_ylim()
        ax.add_patch(matplotlib.patches.Rectangle((zx0, zy0), zx1 - zx0, zy1 - zy0, fill=False,
                                                  ls="--", lw=1.0, ec="black", zorder=9))
        ax.annotate("close-up", (zx1, zy1), xytext=(3, 3), textcoords="offset points", fontsize=8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _zoom_panel(az, plan: Plan, spec, colours):
    """Draw the first pass close up; return its (x, y) limits and whether it wants a legend."""
    if not plan.passes:
        az.text(0.5, 0.5, "no pass in this plan", ha="center", va="center", transform=az.transAxes)
        az.set_axis_off()
        return None, False
    p = plan.passes[0]
    lanes = [ln for ln in geometry.lanes(plan) if ln.pass_index == p.index]
    gn, ge = geometry.grid_ned(plan)
    sel = np.array([g.pass_index == p.index for g in plan.grid], bool)
    n0, e0, h0 = geometry.gate(plan, p.index)
    length = float(plan.ship.get("length_m", spec.ship.length_m if spec else 60.0))
    beam = float(plan.ship.get("beam_m", spec.ship.beam_m if spec else 10.0))
    hull = _ship_outline(n0, e0, h0, length, beam)
    pts = [hull] + [np.column_stack([ln.east, ln.north]) for ln in lanes]
    if sel.any():
        pts.append(np.column_stack([ge[sel], gn[sel]]))
    (xlo, xhi), (ylo, yhi) = _limits(pts, pad=0.15)
    view = max(xhi - xlo, yhi - ylo)
    tr = plan.ship_track
    az.plot(tr.east, tr.north, color="#606060", lw=1.0, label="ship track", zorder=1)
    az.add_patch(MplPolygon(hull, closed=True, facecolor="#bdbdbd", edgecolor="black", lw=1.0,
                            alpha=0.55, zorder=2, label=f"ship at gate, t = {p.t_gate:.0f} s"))
    arrow = view * 0.1
    az.annotate("", xy=(e0 + arrow * math.sin(math.radians(h0)), n0 + arrow * math.cos(math.radians(h0))),
                xytext=(e0, n0), arrowprops=dict(arrowstyle="-|>", color="black", lw=1.8), zorder=6)
    for ln in lanes:
        c = colours[ln.vehicle]
        az.plot(ln.east, ln.north, color=c, lw=2.5, zorder=4, label=f"lane {ln.lane}: {ln.vehicle}")
        if len(lanes) <= 20:
            az.annotate(str(ln.lane), (ln.east[0], ln.north[0]), xytext=(0, 4), textcoords="offset points",
                        ha="center", va="bottom", fontsize=8, color=c, weight="bold", zorder=7)
        _direction_arrows(az, ln.east, ln.north, c, every_m=max(view / 4, 1.0), mutation_scale=12)
    # the rest of each vehicle's path, faint, so run-in and run-out show in context
    for v in plan.vehicles:
        if any(ln.vehicle == v.name for ln in lanes):
            az.plot([w.east for w in v.waypoints], [w.north for w in v.waypoints], color=colours[v.name],
                    lw=0.8, alpha=0.35, zorder=3)
    if sel.any():
        az.plot(ge[sel], gn[sel], ".", color="black", ms=2.5, zorder=5,
                label=f"grid points where measured ({int(sel.sum())})")
    az.set_xlabel("east of origin (m)")
    az.set_ylabel("north of origin (m)")
    az.grid(True, lw=0.4, alpha=0.5)
    az.set_title(f"pass {p.index} close up: ship heading {p.heading_deg:03.0f}°, {p.direction}, "
                 f"{len(lanes)} lanes", fontsize=10)
    return ((xlo, xhi), (ylo, yhi)), len(lanes) <= 12


def write(plan: Plan, spec, directory: Path) -> list[Path]:
    path = Path(directory) / "plan.png"
    render(plan, spec, path)
    return [path]
