"""A small synthetic Plan for the export tests: two vehicles, one reciprocal pass, a loiter,
speed changes, a dive from and a climb to the surface, an operating area with a keep-out zone.

Built from physics, not typed-in numbers: the ship steams north at a steady speed along
east = 0; each AUV runs south on its lane (east = +/-1.5 m) and every waypoint time follows
from distance over speed, so the plan is internally consistent (what `schedule.csv` checks).
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np

from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.plan import GridPoint, Pass, Plan, VehiclePlan, Waypoint
from fleetplan.spec import AreaSection, FleetSection, LatLon, ShipSection, SurveySection, SurveySpec
from fleetplan.track import LocalTrack

ORIGIN = Origin(47.98, -116.56)          # Lake Pend Oreille, Bayview (the paper's range)
EPOCH = datetime(2026, 12, 14, 18, 0, 0, tzinfo=timezone.utc)
SHIP_SPEED_MPS = 3.0
T_GATE_S = 900.0
DEPTH_M = 10.0
LANE_SPACING_M = 3.0
EXTENT_M = (-30.0, 30.0)
SAMPLE_SPACING_M = 5.0
MEASURE_SPEED_MPS = 1.5


def _ship_track() -> LocalTrack:
    t = np.arange(0.0, 1800.0 + 1e-9, 10.0)
    north = SHIP_SPEED_MPS * (t - T_GATE_S)
    return LocalTrack(t=t, north=north, east=np.zeros_like(t), heading_deg=np.zeros_like(t),
                      speed_mps=np.full_like(t, SHIP_SPEED_MPS))


def _path(name: str, lane: int, east_m: float, launch_ne: tuple[float, float],
          transit_speed: float) -> tuple[VehiclePlan, list[GridPoint]]:
    """Waypoints backwards in time from the start of the measure leg, which the pass fixes."""
    closing = SHIP_SPEED_MPS + MEASURE_SPEED_MPS           # reciprocal: relative speed
    # ship-frame x of a vehicle at north n, time t: x = n - ship_north(t); measure x from fore to aft
    t_meas0 = T_GATE_S - EXTENT_M[1] / closing
    t_meas1 = T_GATE_S - EXTENT_M[0] / closing
    n_meas0 = -MEASURE_SPEED_MPS * (t_meas0 - T_GATE_S)    # vehicle at north 0 at the gate time
    n_meas1 = -MEASURE_SPEED_MPS * (t_meas1 - T_GATE_S)
    run_in_m, run_out_m = 40.0, 20.0
    lo_n, lo_e = n_meas0 + run_in_m + 30.0, east_m + 20.0 + 25.0 * lane   # loiters 25 m apart
    loiter = [(lo_n, lo_e), (lo_n + 30.0, lo_e), (lo_n + 30.0, lo_e + 16.0), (lo_n, lo_e + 16.0)]
    # (north, east, depth, speed, leg, pass, lane) of each waypoint; the last has speed 0
    legs = [
        (launch_ne[0], launch_ne[1], 0.0, transit_speed, "transit", None, None),
        (*loiter[0], DEPTH_M, 1.0, "loiter", None, None),
        (*loiter[1], DEPTH_M, 1.0, "loiter", None, None),
        (*loiter[2], DEPTH_M, 1.0, "loiter", None, None),
        (*loiter[3], DEPTH_M, 1.2, "transit", None, None),
        (n_meas0 + run_in_m, east_m, DEPTH_M, MEASURE_SPEED_MPS, "run_in", 0, lane),
        (n_meas0, east_m, DEPTH_M, MEASURE_SPEED_MPS, "measure", 0, lane),
        (n_meas1, east_m, DEPTH_M, MEASURE_SPEED_MPS, "run_out", 0, lane),
        (n_meas1 - run_out_m, east_m, DEPTH_M, transit_speed, "recover", None, None),
        (launch_ne[0] - 200.0, launch_ne[1], 0.0, 0.0, "recover", None, None),
    ]
    idx_meas = 6
    times = [0.0] * len(legs)
    times[idx_meas] = t_meas0
    # a straight line at constant speed through the water, dives and climbs included
    for i in range(idx_meas - 1, -1, -1):
        d = math.dist(legs[i][:3], legs[i + 1][:3])
        times[i] = times[i + 1] - d / legs[i][3]
    for i in range(idx_meas + 1, len(legs)):
        d = math.dist(legs[i - 1][:3], legs[i][:3])
        times[i] = times[i - 1] + d / legs[i - 1][3]
    north = np.array([w[0] for w in legs])
    east = np.array([w[1] for w in legs])
    lat, lon = ned_to_geodetic(north, east, ORIGIN)
    wps = tuple(Waypoint(t=times[i], north=float(north[i]), east=float(east[i]), depth=w[2],
                         lat=float(lat[i]), lon=float(lon[i]), speed=w[3], leg=w[4],
                         pass_index=w[5], lane=w[6]) for i, w in enumerate(legs))
    grid = []
    for x in np.arange(EXTENT_M[1], EXTENT_M[0] - 1e-9, -SAMPLE_SPACING_M):
        t = T_GATE_S - x / closing
        grid.append(GridPoint(pass_index=0, lane=lane, vehicle=name, x=float(x),
                              y=east_m, depth=DEPTH_M, t=float(t)))
    return VehiclePlan(name, wps), grid


def synthetic_plan() -> Plan:
    v1, g1 = _path("auv1", 0, -LANE_SPACING_M / 2, (120.0, -60.0), 1.8)
    v2, g2 = _path("auv2", 1, LANE_SPACING_M / 2, (120.0, -40.0), 1.6)
    duration = max(v.waypoints[-1].t for v in (v1, v2)) - min(v.waypoints[0].t for v in (v1, v2))
    return Plan(epoch=EPOCH, origin=ORIGIN, ship_track=_ship_track(),
                passes=(Pass(0, 0.0, T_GATE_S, "reciprocal"),),
                vehicles=(v1, v2), grid=tuple(g1 + g2),
                summary={"duration_s": duration},
                ship={"length_m": 60.0, "beam_m": 10.0, "draft_m": 3.0})


def _latlon(north: float, east: float) -> LatLon:
    lat, lon = ned_to_geodetic(north, east, ORIGIN)
    return LatLon(float(lat), float(lon))


def synthetic_spec() -> SurveySpec:
    area = tuple(_latlon(n, e) for n, e in ((-400, -200), (-400, 200), (400, 200), (400, -200)))
    keep_out = (tuple(_latlon(n, e) for n, e in ((-300, 100), (-300, 150), (-250, 150), (-250, 100))),)
    return SurveySpec(
        survey=SurveySection(headings_deg=(0.0,), depth_m=DEPTH_M, lane_spacing_m=LANE_SPACING_M,
                             lanes=2, sample_spacing_m=SAMPLE_SPACING_M, extent_m=EXTENT_M),
        fleet=FleetSection(vehicles=("auv1", "auv2"), speed_mps=(0.8, 1.5, 2.0),
                           turn_radius_m=8.0, launch=_latlon(120.0, -50.0)),
        ship=ShipSection(length_m=60.0, beam_m=10.0, draft_m=3.0),
        area=AreaSection(polygon=area, keep_out=keep_out))


def scaled_plan(n_vehicles: int, n_passes: int) -> Plan:
    """A bigger plan of the same shape, for timing the exports: `n_vehicles` on lanes 3 m apart,
    the pass pattern repeated `n_passes` times further north along the ship's track."""
    import dataclasses
    base = synthetic_plan()
    span_s = max(v.waypoints[-1].t for v in base.vehicles) - min(v.waypoints[0].t for v in base.vehicles)
    step_s = span_s + 60.0
    step_n = SHIP_SPEED_MPS * step_s
    vehicles, grid, passes = [], [], []
    for k in range(n_vehicles):
        src = base.vehicles[k % 2]
        shift_e = LANE_SPACING_M * (k - k % 2) - LANE_SPACING_M * (n_vehicles // 2)
        wps = []
        for p in range(n_passes):
            for w in src.waypoints:
                n, e = w.north + p * step_n, w.east + shift_e
                lat, lon = ned_to_geodetic(n, e, ORIGIN)
                wps.append(dataclasses.replace(w, t=w.t + p * step_s, north=n, east=e, lat=float(lat),
                                               lon=float(lon), pass_index=None if w.pass_index is None
                                               else p, lane=None if w.lane is None else k,
                                               speed=w.speed if w.speed > 0 else 1.5))
        wps[-1] = dataclasses.replace(wps[-1], speed=0.0)
        vehicles.append(VehiclePlan(f"auv{k + 1}", tuple(wps)))
        for p in range(n_passes):
            grid += [dataclasses.replace(g, pass_index=p, lane=k, vehicle=f"auv{k + 1}",
                                         y=g.y + shift_e, t=g.t + p * step_s)
                     for g in base.grid if g.vehicle == src.name]
    for p in range(n_passes):
        passes.append(Pass(p, 0.0, T_GATE_S + p * step_s, "reciprocal"))
    t = np.arange(0.0, T_GATE_S * 2 + n_passes * step_s, 10.0)
    track = LocalTrack(t=t, north=SHIP_SPEED_MPS * (t - T_GATE_S), east=np.zeros_like(t),
                       heading_deg=np.zeros_like(t), speed_mps=np.full_like(t, SHIP_SPEED_MPS))
    return Plan(epoch=EPOCH, origin=ORIGIN, ship_track=track, passes=tuple(passes),
                vehicles=tuple(vehicles), grid=tuple(grid), summary={"duration_s": n_passes * step_s},
                ship=dict(base.ship))
