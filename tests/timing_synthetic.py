"""A closed-form-style plan built by hand, for testing the timing optimiser on its own.

The ship steams a four-heading ranging pattern through a range centre at constant speed; the
formation meets it on reciprocal lanes 3 m apart. Each vehicle transits straight and waits in
whole laps of a 10 m circle at cruise speed before each run-in, as a naive planner would. The
numbers are physical (a 60 m ship at 3 m/s, 1.5 m/s AUVs) but the geometry is simple, so a
test can reason about what the optimiser must do with it.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np

from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.plan import GridPoint, Pass, Plan, VehiclePlan, Waypoint
from fleetplan.spec import FleetSection, ShipSection, SurveySection, SurveySpec
from fleetplan.timing.paths import loiter_lap
from fleetplan.track import LocalTrack, RouteWaypoint, ShipTrack

ORIGIN = Origin(47.98, -116.56)
EPOCH = datetime(2026, 6, 1, 12, 0, tzinfo=timezone.utc)


def make_spec(n_vehicles: int = 7, headings=(0.0, 90.0, 180.0, 270.0), ship_speed=None, **fleet) -> SurveySpec:
    names = tuple(f"auv{i + 1}" for i in range(n_vehicles))
    return SurveySpec(SurveySection(headings_deg=tuple(headings), depth_m=6.0),
                      FleetSection(vehicles=names, **fleet), ShipSection(speed_mps=ship_speed))


def make_case(n_vehicles: int = 7, headings=(0.0, 90.0, 180.0, 270.0), ship_speed_mps: float = 3.0,
              half_line_m: float = 600.0, launch=(-250.0, -250.0), cruise: float = 1.5,
              lane_spacing_m: float = 3.0, depth_m: float = 6.0, route: bool = False,
              lead_in_m: float = 900.0):
    """(plan, track): a ship track through the centre at each heading and a naive fleet plan."""
    # ship: pass lines through the centre joined by straight connectors, constant speed
    verts = []
    for h in headings:
        u = np.array([math.cos(math.radians(h)), math.sin(math.radians(h))])
        verts += [-half_line_m * u, half_line_m * u]
    # a lead-in before the first pass gives the fleet time to get there from launch
    h0 = math.radians(headings[0])
    verts.insert(0, -(half_line_m + lead_in_m) * np.array([math.cos(h0), math.sin(h0)]))
    verts = np.array(verts)
    seg = np.hypot(*np.diff(verts, axis=0).T)
    tv = np.concatenate([[0.0], np.cumsum(seg)]) / ship_speed_mps
    t = np.arange(0.0, tv[-1] + 1e-9, 1.0)
    n = np.interp(t, tv, verts[:, 0])
    e = np.interp(t, tv, verts[:, 1])
    hd = np.degrees(np.arctan2(np.gradient(e), np.gradient(n))) % 360.0
    lat, lon = ned_to_geodetic(n, e, ORIGIN)
    rw = tuple(RouteWaypoint(float(a), float(b), f"wp{i}") for i, (a, b) in
               enumerate(zip(*ned_to_geodetic(verts[:, 0], verts[:, 1], ORIGIN))))
    track = ShipTrack(EPOCH, t, lat, lon, hd, np.full_like(t, ship_speed_mps),
                      source="synthetic", route=rw if route else None)
    local = LocalTrack(t, n, e, hd, np.full_like(t, ship_speed_mps))

    passes, grid, per_vehicle = [], [], [[] for _ in range(n_vehicles)]
    closing = ship_speed_mps + cruise
    lanes = (np.arange(n_vehicles) - (n_vehicles - 1) / 2) * lane_spacing_m
    for k, h in enumerate(headings):
        t_gate = tv[2 * k + 1] + half_line_m / ship_speed_mps
        hr = math.radians(h)
        u = np.array([math.cos(hr), math.sin(hr)])
        stbd = np.array([-math.sin(hr), math.cos(hr)])
        t_m0, t_m1 = t_gate - 60.0 / closing, t_gate + 60.0 / closing
        s_m0 = -cruise * (t_m0 - t_gate)
        s_m1 = -cruise * (t_m1 - t_gate)
        s_in, s_out = s_m0 + 40.0, s_m1 - 20.0
        times = (t_m0 - 40.0 / cruise, t_m0, t_m1, t_m1 + 20.0 / cruise)
        passes.append(Pass(k, h, float(t_gate), "reciprocal"))
        for i, y in enumerate(lanes):
            pts = [s * u + y * stbd for s in (s_in, s_m0, s_m1, s_out)]
            for (tt, p, leg) in zip(times, pts, ("run_in", "measure", "run_out", None)):
                per_vehicle[i].append((tt, p, leg, k, i))
            for x in np.arange(-60.0, 60.1, 10.0):
                tg = t_gate - x / closing
                grid.append(GridPoint(k, i, f"auv{i + 1}", float(x), float(y), depth_m, float(tg)))
    vehicles = []
    for i in range(n_vehicles):
        rows = []
        # each vehicle starts from its own point on a line 28 m apart, so the naive plan keeps
        # its separation on the straight launch transits
        pos = np.array(launch, float) + np.array([-20.0 * i, 20.0 * i])
        home = pos.copy()
        blocks = [per_vehicle[i][4 * k:4 * k + 4] for k in range(len(headings))]
        # launch staggered, transit straight, then whole laps of a 10 m circle before the run-in
        for b in blocks:
            t_in, p_in = b[0][0], b[0][1]
            if rows:
                pos = rows[-1][1]
                t_from = rows[-1][0]
            else:
                t_from = 5.0 * i   # staggered launch: the naive plan keeps its separation
                rows.append((t_from, pos, "transit", None, None, cruise))
            D = float(np.hypot(*(p_in - pos)))
            h = math.radians(headings[b[0][3]]) + math.pi
            lap = loiter_lap(float(p_in[0]), float(p_in[1]), h, 10.0, 1)
            lap_m = float(np.sum(np.hypot(*np.diff(lap, axis=0).T)))
            period = lap_m / cruise
            T = t_in - t_from
            n = max(0, int(math.floor((T - D / cruise) / period)))
            v_tr = D / (T - n * period)
            rows[-1] = (t_from, pos, "transit", None, None, v_tr)
            t_at = t_from + D / v_tr
            for k in range(n):
                tk = t_at + k * period
                for j in range(len(lap) - 1):
                    rows.append((tk, lap[j], "loiter", None, None, cruise))
                    tk += float(np.hypot(*(lap[j + 1] - lap[j]))) / cruise
            for tt, p, leg, k, lane in b[:3]:
                rows.append((tt, p, leg, k, lane, cruise))
            rows.append((b[3][0], b[3][1], "transit", None, None, cruise))
        end = rows[-1]
        rows[-1] = (end[0], end[1], "transit", None, None, cruise)
        rows.append((end[0] + np.hypot(*(home - end[1])) / cruise, home, "recover", None, None, 0.0))
        wps = []
        for tt, p, leg, k, lane, v in rows:
            la, lo = ned_to_geodetic(p[0], p[1], ORIGIN)
            wps.append(Waypoint(float(tt), float(p[0]), float(p[1]), 0.0 if leg in ("recover",) else depth_m,
                                float(la), float(lo), float(v), leg, k, lane))
        vehicles.append(VehiclePlan(f"auv{i + 1}", tuple(wps)))
    plan = Plan(EPOCH, ORIGIN, local, tuple(passes), tuple(vehicles), tuple(grid),
                summary={"duration_s": float(max(v.waypoints[-1].t for v in vehicles))})
    return plan, track
