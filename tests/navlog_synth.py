"""A small synthetic vehicle-log generator for the navigation tests: kinematic truth on a course,
then each sensor with its own, separately switchable error. Not a simulator (that is sim_stub):
no dynamics beyond a turn-rate limit, no magnetics beyond a compass deviation near a ship.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fleetplan.agent.controllers import lookahead_heading
from fleetplan.geodesy import ned_to_geodetic
from fleetplan.nav.course import Course, load_course
from fleetplan.vlog import VehicleLog

ROOT = Path(__file__).resolve().parents[1]
BAYVIEW = ROOT / "missions" / "bayview" / "course.toml"


@dataclass(frozen=True)
class Ship:
    """A ship on a straight track carrying transponders (ship frame x bow, y starboard, z down)."""

    start: tuple[float, float] = (-40.0, -120.0)
    heading_deg: float = 90.0
    speed_mps: float = 0.6
    transponders: tuple[tuple[str, float, float, float], ...] = (
        ("S1", 20.0, 0.0, 5.0), ("S2", -20.0, 0.0, 5.0), ("S3", 0.0, 6.0, 5.0))
    report_interval_s: float = 1.0
    report_sigma_m: float = 0.05
    deviation_deg: float = 10.0       # compass deviation at the ship (paper Fig. 9: +-10 deg)
    deviation_radius_m: float = 15.0
    anomaly_nT: float = 8000.0        # the total-field anomaly at the ship (paper Fig. 9: ~8000 nT)


@dataclass(frozen=True)
class Synth:
    course: Course
    seed: int = 0
    laps: int = 3
    run_in_m: float = 30.0
    surface_s: float = 20.0           # GPS fixes at the surface before the dive
    gps: bool = True
    gps_sigma_m: float = 2.0
    sensor_dt_s: float = 0.25         # the paper's 4 Hz
    truth_dt_s: float = 0.05
    max_turn_dps: float = 8.0
    # errors (each off by default in `clean()`)
    current_mps: tuple[float, float] = (0.08, -0.05)
    speed_scale: float = 1.04          # true water speed / speed from RPM
    speed_sigma_mps: float = 0.03
    compass_bias_deg: float = 1.5
    compass_sigma_deg: float = 0.5
    declination_deg: float = 15.6
    range_scale: float = 1.005         # assumed / true sound speed
    range_sigma_m: float = 0.15
    range_interval_s: float = 30.0
    drop_prob: float = 0.05
    multipath_prob: float = 0.0
    multipath_m: tuple[float, float] = (3.0, 8.0)
    beacons_heard: tuple[str, ...] | None = None   # None: all
    imu: bool = True
    gyro_bias_dps: float = 0.02
    gyro_sigma_dps: float = 0.05
    depth_sensor: bool = True
    attitude: bool = True
    ship: Ship | None = None
    heading_wobble_deg: float = 1.0     # slow yaw oscillation (waves) the filter must follow


def bayview(**kw) -> Synth:
    return Synth(course=load_course(BAYVIEW), **kw)


def clean(s: Synth) -> Synth:
    """The same run with every sensor error switched off (noise kept tiny)."""
    return replace(s, current_mps=(0.0, 0.0), speed_scale=1.0, compass_bias_deg=0.0,
                   range_scale=1.0, drop_prob=0.0, multipath_prob=0.0, gyro_bias_dps=0.0)


def _path(s: Synth) -> list[tuple[float, float]]:
    wps = s.course.waypoints()
    h0 = math.radians(s.course.legs[0][1])
    run_in = (wps[0][0] - s.run_in_m * math.cos(h0), wps[0][1] - s.run_in_m * math.sin(h0))
    pts = [run_in]
    for lap in range(s.laps):
        pts.extend(wps if lap == 0 else wps)
    return pts


def truth(s: Synth) -> dict[str, np.ndarray]:
    rng = np.random.default_rng([s.seed, 1])
    pts = _path(s)
    dt = s.truth_dt_s
    n, e = pts[0]
    seg = 0
    psi = math.atan2(pts[1][1] - pts[0][1], pts[1][0] - pts[0][0])
    v = s.course.speed_mps
    cn, ce = s.current_mps
    max_rate = math.radians(s.max_turn_dps)
    wob_a = math.radians(s.heading_wobble_deg)
    wob_w = TWO_PI / 7.0
    wob_phase = rng.uniform(0, TWO_PI)
    out = {k: [] for k in ("t", "north_m", "east_m", "heading", "rate")}
    t = 0.0
    while seg < len(pts) - 1:
        la = lookahead_heading(n, e, pts[seg], pts[seg + 1], s.course.lookahead_m)
        if la.along_track_m >= la.segment_length_m - 2.0:
            seg += 1
            continue
        wobble = wob_a * math.sin(wob_w * t + wob_phase)
        err = math.remainder(la.heading_rad + wobble - psi, TWO_PI)
        rate = max(-max_rate, min(max_rate, 0.8 * err))
        out["t"].append(t)
        out["north_m"].append(n)
        out["east_m"].append(e)
        out["heading"].append(psi)
        out["rate"].append(rate)
        psi_m = psi + 0.5 * rate * dt
        n += dt * (v * math.cos(psi_m) + cn)
        e += dt * (v * math.sin(psi_m) + ce)
        psi = math.remainder(psi + rate * dt, TWO_PI)
        t += dt
    tr = {k: np.asarray(x) for k, x in out.items()}
    tr["depth_m"] = np.where(tr["t"] < s.surface_s, 0.0, s.course.depth_m)
    return tr


TWO_PI = 2.0 * math.pi


def _interp_truth(tr, t):
    n = np.interp(t, tr["t"], tr["north_m"])
    e = np.interp(t, tr["t"], tr["east_m"])
    z = np.interp(t, tr["t"], tr["depth_m"])
    return n, e, z


def _ship_pos(ship: Ship, t):
    h = math.radians(ship.heading_deg)
    return (ship.start[0] + ship.speed_mps * t * math.cos(h),
            ship.start[1] + ship.speed_mps * t * math.sin(h), h)


def _transponder_pos(s: Synth, tid: str, t: float) -> tuple[float, float, float]:
    for tp in s.course.transponders:
        if tp.id == tid:
            return tp.north_m, tp.east_m, tp.depth_m
    sn, se, h = _ship_pos(s.ship, t)
    for sid, x, y, z in s.ship.transponders:
        if sid == tid:
            return (sn + x * math.cos(h) - y * math.sin(h), se + x * math.sin(h) + y * math.cos(h), z)
    raise KeyError(tid)


def make_log(s: Synth) -> VehicleLog:
    rng = np.random.default_rng([s.seed, 2])
    tr = truth(s)
    t_end = float(tr["t"][-1])
    ts = np.arange(0.0, t_end, s.sensor_dt_s)
    n, e, z = _interp_truth(tr, ts)
    psi = np.interp(ts, tr["t"], np.unwrap(tr["heading"]))
    rate = np.interp(ts, tr["t"], tr["rate"])
    m = len(ts)
    streams: dict[str, dict] = {}
    # compass: magnetic = true - declination + bias (+ deviation near the ship) + noise
    dev = np.zeros(m)
    anomaly = np.zeros(m)
    if s.ship is not None:
        sn, se, _ = _ship_pos(s.ship, ts)
        d = np.hypot(np.asarray(sn) - n, np.asarray(se) - e)
        shape = np.exp(-(d / s.ship.deviation_radius_m) ** 2)
        dev = s.ship.deviation_deg * shape * np.sin(ts / 3.0)
        anomaly = s.ship.anomaly_nT * shape
    comp = (np.degrees(psi) - s.declination_deg + s.compass_bias_deg + dev
            + rng.normal(0, s.compass_sigma_deg, m))
    streams["compass"] = {"t": ts, "heading_deg": np.mod(comp, 360.0)}
    streams["speed"] = {"t": ts, "speed_mps": s.course.speed_mps / s.speed_scale
                        + rng.normal(0, s.speed_sigma_mps, m)}
    if s.depth_sensor:
        streams["depth"] = {"t": ts, "depth_m": z + rng.normal(0, 0.03, m)}
    if s.attitude:
        streams["attitude"] = {"t": ts, "roll_deg": rng.normal(0, 0.3, m),
                               "pitch_deg": rng.normal(0, 0.3, m)}
    if s.imu:
        zero = np.zeros(m)
        streams["imu"] = {"t": ts, "ax": zero, "ay": zero, "az": zero - 9.81, "wx": zero, "wy": zero,
                          "wz": rate + math.radians(s.gyro_bias_dps)
                          + rng.normal(0, math.radians(s.gyro_sigma_dps), m)}
    if s.ship is not None:
        b_earth = 53000.0
        streams["mag"] = {"t": ts, "bx_nT": np.full(m, 18000.0) + anomaly,
                          "by_nT": np.zeros(m) + rng.normal(0, 20, m),
                          "bz_nT": np.full(m, math.sqrt(b_earth ** 2 - 18000.0 ** 2))}
    if s.gps:
        tg = np.arange(0.0, min(s.surface_s, t_end), 1.0)
        gn, ge, _ = _interp_truth(tr, tg)
        lat, lon = ned_to_geodetic(gn + rng.normal(0, s.gps_sigma_m, len(tg)),
                                   ge + rng.normal(0, s.gps_sigma_m, len(tg)), s.course.origin)
        streams["gps"] = {"t": tg, "lat": np.atleast_1d(lat), "lon": np.atleast_1d(lon)}
    # transponders
    ids = [tp.id for tp in s.course.transponders]
    brow = {"beacon": [], "t": [], "north_m": [], "east_m": [], "depth_m": []}
    for tp in s.course.transponders:
        for k, v in zip(brow, (tp.id, 0.0, tp.north_m, tp.east_m, tp.depth_m)):
            brow[k].append(v)
    if s.ship is not None:
        ids += [sid for sid, *_ in s.ship.transponders]
        for tb in np.arange(0.0, t_end, s.ship.report_interval_s):
            for sid, *_ in s.ship.transponders:
                bn, be, bz = _transponder_pos(s, sid, float(tb))
                for k, v in zip(brow, (sid, float(tb), bn + rng.normal(0, s.ship.report_sigma_m),
                                       be + rng.normal(0, s.ship.report_sigma_m), bz)):
                    brow[k].append(v)
    streams["beacons"] = {k: np.asarray(v, dtype=object if k == "beacon" else float)
                          for k, v in brow.items()}
    heard = ids if s.beacons_heard is None else [i for i in ids if i in s.beacons_heard]
    c_true = s.course.sound_speed_mps / s.range_scale
    rows = []
    for tp_ in np.arange(1.0, t_end - 2.0, s.range_interval_s):
        p0 = _interp_truth(tr, tp_)
        if p0[2] <= 0.0:
            continue  # modem off at the surface
        for tid in heard:
            if rng.uniform() < s.drop_prob:
                continue
            tb = tp_
            for _ in range(3):  # reply time: the ping reaches the transponder
                b = _transponder_pos(s, tid, tb)
                d_out = math.dist(p0, b)
                tb = tp_ + d_out / c_true
            tr_ = tb + d_out / c_true
            for _ in range(3):  # reception: the reply catches the moving vehicle
                p1 = _interp_truth(tr, tr_)
                d_back = math.dist(p1, b)
                tr_ = tb + d_back / c_true
            reported = s.range_scale * 0.5 * (d_out + d_back) + rng.normal(0, s.range_sigma_m)
            if s.multipath_prob and rng.uniform() < s.multipath_prob:
                reported += rng.uniform(*s.multipath_m)
            rows.append((tr_, tid, reported))
    rows.sort()
    streams["ranges"] = {"t": np.array([r[0] for r in rows]),
                         "beacon": np.array([r[1] for r in rows], dtype=object),
                         "range_m": np.array([r[2] for r in rows])}
    streams["truth"] = {"t": ts, "north_m": n, "east_m": e, "depth_m": z,
                        "roll_deg": np.zeros(m), "pitch_deg": np.zeros(m),
                        "heading_deg": np.mod(np.degrees(psi), 360.0),
                        "speed_mps": np.full(m, s.course.speed_mps)}
    tables = {k: {c: np.asarray(v) for c, v in tab.items()} for k, tab in streams.items()}
    return VehicleLog(vehicle="auv1", epoch=s.course.epoch, origin=s.course.origin, streams=tables,
                      sound_speed_mps=s.course.sound_speed_mps, declination_deg=s.declination_deg,
                      source="synthetic")


def horizontal_error(nav: dict, log: VehicleLog, t_min: float = 0.0) -> np.ndarray:
    """|estimate - truth| at each nav row (truth interpolated), fixed rows after t_min only."""
    tru = log.streams["truth"]
    sel = (nav["fixed"] > 0) & (nav["t"] >= t_min)
    t = nav["t"][sel]
    return np.hypot(nav["north_m"][sel] - np.interp(t, tru["t"], tru["north_m"]),
                    nav["east_m"][sel] - np.interp(t, tru["t"], tru["east_m"]))


def without(log: VehicleLog, *streams: str) -> VehicleLog:
    return replace(log, streams={k: v for k, v in log.streams.items() if k not in streams})


def cut(log: VehicleLog, t_cut: float) -> VehicleLog:
    """The log as it stood at t_cut: every row stamped later removed."""
    out = {}
    for k, tab in log.streams.items():
        keep = tab["t"] <= t_cut
        out[k] = {c: v[keep] for c, v in tab.items()}
    return replace(log, streams=out)


def fly_sim(seed: int, interval: float, laps: int = 3, surface_s: float = 20.0,
            sim_overrides: dict | None = None, crab: bool = True):
    """Fly the Bayview course closed loop in sim_stub (its dynamics and sensor models) with the
    paper's controllers steering on the on-board estimate, as the agent will.

    Returns (VehicleLog with truth, horizontal errors of the in-loop estimates, wall s, sim s).
    """
    import time

    from fleetplan.agent.controllers import (DepthGains, DepthState, HeadingGains, RpmFit,
                                             crab_corrected, depth_control, heading_control)
    from fleetplan.nav.onboard import OnboardConfig, OnboardFilter
    from fleetplan.vehicle_io import Actuators
    from sim_stub.config import load_sim_config
    from sim_stub.world import World

    course = load_course(BAYVIEW)
    wps = course.waypoints()
    h0 = math.radians(course.legs[0][1])
    run_in = (wps[0][0] - 30.0 * math.cos(h0), wps[0][1] - 30.0 * math.sin(h0))
    path = [run_in] + wps * laps
    overrides = {"ranging": {"interval_s": interval, "beacons": [
        {"id": tp.id, "north_m": tp.north_m, "east_m": tp.east_m, "depth_m": tp.depth_m}
        for tp in course.transponders]},
        "site": {"lat": course.origin.lat, "lon": course.origin.lon}}
    for table, values in (sim_overrides or {}).items():   # e.g. harsher water or acoustics
        overrides[table] = {**overrides.get(table, {}), **values}
    world = World.single(origin=course.origin, epoch=course.epoch, seed=seed,
                         config=load_sim_config(None, overrides), north_m=run_in[0],
                         east_m=run_in[1], depth_m=0.0, heading_deg=course.legs[0][1],
                         speed_mps=course.speed_mps)
    driver = world.drivers()["auv1"]
    filt = OnboardFilter(OnboardConfig(declination_deg=world.declination_deg,
                                       sound_speed_mps=world.c_assumed), origin=course.origin)
    fit = RpmFit(slope_mps_per_rpm=float(world.vehicle_params["propulsion"]["speed_per_rpm"]))
    dgains, hgains = DepthGains(), HeadingGains()
    dstate = DepthState()
    depth = pitch = 0.0
    seg = 0
    tick = 0.25
    est_rows = []
    wall0 = time.perf_counter()
    while seg < len(path) - 1 and world.t < 4000.0:
        world.step(tick)
        for r in driver.read():
            filt.process(r)
            if r.stream == "depth":
                depth = r.row["depth_m"]
            elif r.stream == "attitude":
                pitch = math.radians(r.row["pitch_deg"])
        est = filt.estimate()
        rudder = 0.0
        if est is not None:
            est_rows.append((est.t, est.north_m, est.east_m, est.fixed))
            la = lookahead_heading(est.north_m, est.east_m, path[seg], path[seg + 1],
                                   course.lookahead_m)
            if la.along_track_m >= la.segment_length_m - 2.0:
                seg += 1
            psi = math.radians(est.heading_deg)
            ref = (crab_corrected(la.heading_rad, psi, est.vel_north_mps, est.vel_east_mps)
                   if crab else la.heading_rad)
            rudder = heading_control(hgains, ref, psi)
        z_ref = 0.0 if world.t < surface_s else course.depth_m
        elevator, dstate = depth_control(dgains, dstate, z_ref, depth, pitch, tick)
        driver.command(Actuators(rpm=fit.rpm(course.speed_mps), rudder_rad=rudder,
                                 elevator_rad=elevator))
    wall = time.perf_counter() - wall0
    log = world.vehicle_log("auv1")
    tru = log.streams["truth"]
    e = np.asarray(est_rows)
    sel = (e[:, 3] > 0) & (e[:, 0] >= surface_s)
    live_err = np.hypot(e[sel, 1] - np.interp(e[sel, 0], tru["t"], tru["north_m"]),
                        e[sel, 2] - np.interp(e[sel, 0], tru["t"], tru["east_m"]))
    return log, live_err, wall, float(world.t)
