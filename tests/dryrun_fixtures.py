"""A short plan for dry-run tests: a ship steaming north at 3 m/s along east = 0 and AUVs running
south on lanes 3 m apart beneath it, one reciprocal pass, about a minute of simulated time.

Built from kinematics, not typed-in results: every waypoint time is distance over speed, the
grid point at ship-frame x is measured when the vehicle reaches it (x = -(v_ship + v_auv)(t - t_gate)).
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np

from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.plan import GridPoint, Pass, Plan, VehiclePlan, Waypoint
from fleetplan.track import LocalTrack

ORIGIN = Origin(47.98, -116.56)
EPOCH = datetime(2026, 12, 14, 18, 0, 0, tzinfo=timezone.utc)
SHIP_MPS = 3.0
AUV_MPS = 1.5
DEPTH_M = 4.0
EXTENT_M = (-15.0, 15.0)
RUN_IN_M = 20.0
RUN_OUT_M = 10.0
TRANSIT_M = 30.0


def short_plan(n_vehicles: int = 2) -> Plan:
    closing = SHIP_MPS + AUV_MPS
    t_transit = math.hypot(TRANSIT_M, DEPTH_M) / AUV_MPS
    t_meas0 = t_transit + RUN_IN_M / AUV_MPS
    t_gate = t_meas0 + EXTENT_M[1] / closing
    n_meas0 = AUV_MPS * (t_gate - t_meas0)           # the vehicle is at north 0 at the gate time
    n_meas1 = -AUV_MPS * (-EXTENT_M[0] / closing)
    vehicles, grid = [], []
    for k in range(n_vehicles):
        east = 3.0 * (k - (n_vehicles - 1) / 2)
        pts = [(n_meas0 + RUN_IN_M + TRANSIT_M, 0.0, "transit", None),
               (n_meas0 + RUN_IN_M, DEPTH_M, "run_in", 0),
               (n_meas0, DEPTH_M, "measure", 0),
               (n_meas1, DEPTH_M, "run_out", 0),
               (n_meas1 - RUN_OUT_M, DEPTH_M, "recover", None),
               (n_meas1 - RUN_OUT_M - 25.0, 0.0, "recover", None)]
        t = 0.0
        wps = []
        for i, (n, d, leg, pas) in enumerate(pts):
            if i:
                pn, pd = pts[i - 1][0], pts[i - 1][1]
                t += math.hypot(n - pn, d - pd) / AUV_MPS
            lat, lon = ned_to_geodetic(n, east, ORIGIN)
            wps.append(Waypoint(t=t, north=n, east=east, depth=d, lat=float(lat), lon=float(lon),
                                speed=AUV_MPS if i < len(pts) - 1 else 0.0, leg=leg, pass_index=pas,
                                lane=k if pas is not None else None))
        name = f"auv{k + 1}"
        vehicles.append(VehiclePlan(name, tuple(wps)))
        for x in np.arange(EXTENT_M[1], EXTENT_M[0] - 1e-9, -1.0):
            grid.append(GridPoint(0, k, name, float(x), east, DEPTH_M, float(t_gate - x / closing)))
    ts = np.arange(-200.0, 400.0 + 1e-9, 1.0)
    track = LocalTrack(t=ts, north=SHIP_MPS * (ts - t_gate), east=np.zeros_like(ts),
                       heading_deg=np.zeros_like(ts))
    rng_tps = []
    for i, (n, e) in enumerate(((120.0, -100.0), (120.0, 100.0), (-120.0, 100.0), (-120.0, -100.0))):
        rng_tps.append({"id": f"r{i + 1}", "north": n, "east": e, "depth_m": 30.0})
    return Plan(epoch=EPOCH, origin=ORIGIN, ship_track=track,
                passes=(Pass(0, 0.0, t_gate, "reciprocal"),), vehicles=tuple(vehicles), grid=tuple(grid),
                summary={"duration_s": max(v.waypoints[-1].t for v in vehicles)},
                ship={"length_m": 60.0, "beam_m": 10.0, "draft_m": 3.0,
                      "transponders": [{"id": "bow", "x": 25.0, "y": 0.0, "z": 2.5},
                                       {"id": "stern", "x": -25.0, "y": 0.0, "z": 2.5}]},
                survey={"survey": {"position_tolerance_m": 1.0, "depth_tolerance_m": 1.0},
                        "fleet": {"speed_mps": [0.8, 1.5, 2.0], "min_separation_m": 2.0}},
                extra={"range": {"transponders": rng_tps}})
