"""Synthetic logs for the post-processing tests and benchmark (independent of sim_stub).

A vehicle flies a waypoint path with line-of-sight guidance in a steady current (so it is off
its lane by tens of centimetres, as real ones are), optionally after a calibration circle; its
sensors are modelled with biases and noise of the paper's class: a magnetic compass with a bias,
an IMU with offsets and gyro biases, RPM speed with a scale error, acoustic round-trip ranges
with a sound-speed error, dropouts and multipath outliers, and a magnetometer with hard- and
soft-iron errors. A run adds a ship (a line of dipoles along its keel, permanent + induced
magnetisation) that passes over a formation, a plan.json, ship.csv and reference.csv.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from fleetplan.attitude import body_to_ned
from fleetplan.csvio import write_csv
from fleetplan.geodesy import Origin
from fleetplan.geomag import earth_field_ned, declination_deg
from fleetplan.vlog import VehicleLog, write_vlog

G = 9.80665
MU0_4PI = 1e-7
ORIGIN = Origin(47.98, -116.56)  # Bayview, the paper's site
EPOCH = datetime(2009, 10, 1, 16, 0, tzinfo=timezone.utc)
C_TRUE = 1450.0   # the water's sound speed
C_ASSUMED = 1480.0  # what the modem assumes


@dataclass
class SensorModel:
    compass_bias_deg: float = 1.5
    compass_noise_deg: float = 1.0
    attitude_noise_deg: float = 0.3
    depth_noise_m: float = 0.03
    speed_scale: float = 1.05
    speed_noise_mps: float = 0.04
    range_noise_m: float = 0.12
    range_period_s: float = 2.0
    range_dropout: float = 0.1
    range_outlier: float = 0.03
    accel_bias: tuple = (0.02, -0.015, 0.03)
    accel_noise: float = 0.02
    gyro_bias: tuple = (0.001, -0.0015, 0.002)
    gyro_noise: float = 0.002
    mag_offset_nT: tuple = (350.0, -520.0, 780.0)
    mag_soft: tuple = ((1.04, 0.03, -0.02), (0.01, 0.97, 0.015), (-0.02, 0.02, 1.02))
    mag_noise_nT: float = 8.0
    rate_hz: float = 20.0      # imu, mag
    slow_hz: float = 4.0       # compass, attitude, depth, speed


@dataclass
class Path_:
    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    depth: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray  # rad, true, unwrapped
    speed: np.ndarray    # through water
    vn: np.ndarray
    ve: np.ndarray
    vd: np.ndarray
    legs: list = field(default_factory=list)  # (t_start, leg, pass, lane)


def fly(start, waypoints, *, t0=0.0, speed=1.5, current=(0.08, -0.05), depth_m=10.0,
        circle_s=0.0, circle_rate_dps=-9.0, lookahead_m=10.0, rate_hz=20.0, seed=0,
        heading0_deg=None, leg_marks=None) -> Path_:
    """Line-of-sight guidance along straight legs through `waypoints` [(n, e), ...].

    `leg_marks` maps a waypoint index to (leg, pass, lane) for the leg that starts there.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n, e = start
    wps = [np.array(w, float) for w in waypoints]
    psi = math.atan2(wps[0][1] - e, wps[0][0] - n) if heading0_deg is None else math.radians(heading0_deg)
    r = 0.0
    out = {k: [] for k in ("t", "n", "e", "psi", "r")}
    t = t0
    legs = []
    rmax = math.radians(10.0)
    if circle_s > 0:
        legs.append((t, "calibrate", None, None))
        for _ in range(int(circle_s * rate_hz)):
            r += (math.radians(circle_rate_dps) - r) * dt / 1.0
            _append(out, t, n, e, psi, r)
            psi += r * dt
            n += dt * (speed * math.cos(psi) + current[0])
            e += dt * (speed * math.sin(psi) + current[1])
            t += dt
    prev = np.array([n, e])
    marks = leg_marks or {}
    legs.append((t, *(marks.get(-1, ("transit", None, None)))))
    for i, wp in enumerate(wps):
        a = prev
        d = wp - a
        L = float(np.hypot(*d)) or 1e-6
        u = d / L
        bearing = math.atan2(u[1], u[0])
        while True:
            rel = np.array([n, e]) - a
            along = float(rel @ u)
            if along >= L:
                break
            xt = float(-rel[0] * u[1] + rel[1] * u[0])  # positive to the right (starboard) of the leg
            psi_d = bearing + math.atan2(-xt, lookahead_m)
            err = (psi_d - psi + math.pi) % (2 * math.pi) - math.pi
            r_cmd = max(-rmax, min(rmax, 0.6 * err))
            r += (r_cmd - r) * dt / 1.0
            _append(out, t, n, e, psi, r)
            psi += r * dt
            n += dt * (speed * math.cos(psi) + current[0])
            e += dt * (speed * math.sin(psi) + current[1])
            t += dt
        prev = wp
        if i in marks:
            legs.append((t, *marks[i]))
    tt = np.array(out["t"])
    psi_a = np.array(out["psi"])
    ra = np.array(out["r"])
    depth = depth_m + 0.15 * np.sin(2 * math.pi * tt / 97.0) + 0.05 * np.sin(2 * math.pi * tt / 13.0 + 1.0)
    vd = np.gradient(depth, tt)
    roll = 2.0 * ra * speed / G + math.radians(0.4) * np.sin(2 * math.pi * tt / 7.3)
    pitch = math.radians(1.0) + math.radians(0.5) * np.sin(2 * math.pi * tt / 11.0 + 0.3)
    sp = np.full(tt.size, speed)
    return Path_(tt, np.array(out["n"]), np.array(out["e"]), depth, roll, pitch, psi_a, sp,
                 sp * np.cos(psi_a) + current[0], sp * np.sin(psi_a) + current[1], vd, legs)


def _append(out, t, n, e, psi, r):
    out["t"].append(t)
    out["n"].append(n)
    out["e"].append(e)
    out["psi"].append(psi)
    out["r"].append(r)


def rot_nb(phi, theta, psi):
    """Body -> NED rotation matrices, (n, 3, 3)."""
    return body_to_ned(phi, theta, psi)


def earth_field() -> np.ndarray:
    # the real site differs from the model (NOTES.md): 1 % stronger and a little rotated
    b = earth_field_ned(ORIGIN.lat, ORIGIN.lon, EPOCH) * 1.01
    return b


def ambient_drift_nT(t):
    return 15.0 * np.sin(2 * math.pi * np.asarray(t) / 5400.0) + 4.0 * np.sin(2 * math.pi * np.asarray(t) / 900.0)


def fixed_beacons():
    names = ["B1", "B2", "B3", "B4"]
    pos = [(-150.0, -150.0, 15.0), (-150.0, 150.0, 16.0), (150.0, 150.0, 14.0), (150.0, -150.0, 15.5)]
    return {"beacon": np.array(names, dtype=object), "t": np.zeros(4),
            "north_m": np.array([p[0] for p in pos]), "east_m": np.array([p[1] for p in pos]),
            "depth_m": np.array([p[2] for p in pos])}


def sensor_log(name: str, path: Path_, *, seed=0, sensors: SensorModel | None = None,
               beacons=None, ship_field=None, declination_in_meta=True, drop_streams=()) -> VehicleLog:
    """The vehicle's sensor streams for `path`. `ship_field(t, n, e, d) -> (n,3) NED nT` adds a ship."""
    s = sensors or SensorModel()
    rng = np.random.default_rng(seed + 1000)
    t = path.t
    R = rot_nb(path.roll, path.pitch, path.heading)
    streams = {}
    decl = declination_deg(ORIGIN.lat, ORIGIN.lon, EPOCH)
    slow = np.arange(0, t.size, int(round(s.rate_hz / s.slow_hz)))
    ts = t[slow]
    streams["compass"] = {"t": ts, "heading_deg": np.mod(np.degrees(path.heading[slow]) - decl + s.compass_bias_deg
                                                          + rng.normal(0, s.compass_noise_deg, ts.size), 360.0)}
    streams["attitude"] = {"t": ts, "roll_deg": np.degrees(path.roll[slow]) + rng.normal(0, s.attitude_noise_deg, ts.size),
                           "pitch_deg": np.degrees(path.pitch[slow]) + rng.normal(0, s.attitude_noise_deg, ts.size)}
    streams["depth"] = {"t": ts, "depth_m": path.depth[slow] + rng.normal(0, s.depth_noise_m, ts.size)}
    streams["speed"] = {"t": ts, "speed_mps": s.speed_scale * path.speed[slow] + rng.normal(0, s.speed_noise_mps, ts.size)}
    # IMU: specific force and body rates consistent with the path
    an = np.gradient(path.vn, t)
    ae = np.gradient(path.ve, t)
    ad = np.gradient(path.vd, t)
    f_ned = np.stack([an, ae, ad - G], 1)
    f_b = np.einsum("nji,nj->ni", R, f_ned)
    dphi = np.gradient(path.roll, t)
    dth = np.gradient(path.pitch, t)
    dpsi = np.gradient(path.heading, t)
    cf, sf, ct, st = np.cos(path.roll), np.sin(path.roll), np.cos(path.pitch), np.sin(path.pitch)
    wx = dphi - st * dpsi
    wy = cf * dth + sf * ct * dpsi
    wz = -sf * dth + cf * ct * dpsi
    w = np.stack([wx, wy, wz], 1)
    fb = f_b + np.array(s.accel_bias) + rng.normal(0, s.accel_noise, f_b.shape)
    wb = w + np.array(s.gyro_bias) + rng.normal(0, s.gyro_noise, w.shape)
    streams["imu"] = {"t": t, "ax": fb[:, 0], "ay": fb[:, 1], "az": fb[:, 2], "wx": wb[:, 0], "wy": wb[:, 1], "wz": wb[:, 2]}
    # ranges: round trips every range_period_s to each beacon
    bc = beacons if beacons is not None else fixed_beacons()
    from fleetplan.vlog import VehicleLog as _VL
    tmp = _VL(name, EPOCH, ORIGIN, {"beacons": bc})
    pings = np.arange(t[0] + 1.0, t[-1] - 1.0, s.range_period_s)
    rows_t, rows_b, rows_r = [], [], []
    for bname in sorted(set(bc["beacon"])):
        # outbound leg at the send time, return at reception; reply time in between
        p_send = _interp_path(path, pings)
        bn, be, bd = tmp.beacon_positions(bname, pings)
        r0 = np.sqrt((p_send[0] - bn) ** 2 + (p_send[1] - be) ** 2 + (p_send[2] - bd) ** 2)
        t_recv = pings + 2 * r0 / C_TRUE
        p_recv = _interp_path(path, t_recv)
        bn2, be2, bd2 = tmp.beacon_positions(bname, pings + r0 / C_TRUE)
        r1 = np.sqrt((p_recv[0] - bn2) ** 2 + (p_recv[1] - be2) ** 2 + (p_recv[2] - bd2) ** 2)
        rep = (C_ASSUMED / C_TRUE) * 0.5 * (r0 + r1) + rng.normal(0, s.range_noise_m, pings.size)
        out = rng.random(pings.size) < s.range_outlier
        rep[out] += rng.uniform(2.0, 20.0, out.sum())
        keep = rng.random(pings.size) >= s.range_dropout
        rows_t.append(t_recv[keep])
        rows_b.append(np.full(keep.sum(), bname, dtype=object))
        rows_r.append(rep[keep])
    rt = np.concatenate(rows_t)
    order = np.argsort(rt, kind="stable")
    streams["ranges"] = {"t": rt[order], "beacon": np.concatenate(rows_b)[order], "range_m": np.concatenate(rows_r)[order]}
    streams["beacons"] = bc
    # magnetometer: AUV hard and soft iron on the body-frame field
    b_ned = earth_field()[None, :] * (1.0 + ambient_drift_nT(t)[:, None] / np.linalg.norm(earth_field()))
    if ship_field is not None:
        b_ned = b_ned + ship_field(t, path.north, path.east, path.depth)
    b_body = np.einsum("nji,nj->ni", R, b_ned)
    raw = b_body @ np.array(s.mag_soft).T + np.array(s.mag_offset_nT) + rng.normal(0, s.mag_noise_nT, b_body.shape)
    raw = np.round(raw / 3.0) * 3.0  # the paper's 3 nT/LSB
    streams["mag"] = {"t": t, "bx_nT": raw[:, 0], "by_nT": raw[:, 1], "bz_nT": raw[:, 2]}
    streams["truth"] = {"t": ts, "north_m": path.north[slow], "east_m": path.east[slow], "depth_m": path.depth[slow],
                        "roll_deg": np.degrees(path.roll[slow]), "pitch_deg": np.degrees(path.pitch[slow]),
                        "heading_deg": np.mod(np.degrees(path.heading[slow]), 360.0), "speed_mps": path.speed[slow]}
    for d in drop_streams:
        streams.pop(d, None)
    return VehicleLog(name, EPOCH, ORIGIN, streams, sound_speed_mps=C_ASSUMED,
                      declination_deg=decl if declination_in_meta else None)


def _interp_path(path: Path_, tq):
    return (np.interp(tq, path.t, path.north), np.interp(tq, path.t, path.east), np.interp(tq, path.t, path.depth))


def survey_vehicle(seed=0, duration_legs=3, **kw) -> tuple[VehicleLog, Path_]:
    """A calibration circle then a lawnmower among four fixed transponders."""
    wps = []
    for i in range(duration_legs):
        y = -60.0 + 40.0 * i
        wps += [(100.0, y), (-100.0, y)] if i % 2 == 0 else [(-100.0, y), (100.0, y)]
    path = fly((-40.0, -90.0), wps, circle_s=kw.pop("circle_s", 50.0), seed=seed)
    return sensor_log("auv1", path, seed=seed, **kw), path


# ----------------------------------------------------------------------------- a whole run

@dataclass
class ShipModel:
    length_m: float = 60.0
    beam_m: float = 10.0
    draft_m: float = 4.0
    dipole_x: tuple = (-22.0, -8.0, 6.0, 20.0)
    dipole_z: float = 2.5
    permanent: tuple = ((1500.0, 200.0, 2500.0), (-800.0, -300.0, 3500.0), (1200.0, 100.0, 3000.0), (-600.0, 250.0, 2000.0))
    susceptibility: tuple = (0.05, 0.02, 0.06)   # A m^2 per nT of Earth field along ship x, y, z


def ship_frame_field(ship: ShipModel, heading_deg: float, p_ship: np.ndarray) -> np.ndarray:
    """Ship's field (ship frame x fwd, y stbd, z down, nT) at points p_ship (n, 3)."""
    be = earth_field()
    h = math.radians(heading_deg)
    # NED -> ship frame (level ship)
    Rsn = np.array([[math.cos(h), math.sin(h), 0], [-math.sin(h), math.cos(h), 0], [0, 0, 1]])
    be_s = Rsn @ be
    out = np.zeros_like(p_ship, dtype=float)
    for x0, mp in zip(ship.dipole_x, ship.permanent):
        m = np.array(mp) + np.array(ship.susceptibility) * be_s
        r = p_ship - np.array([x0, 0.0, ship.dipole_z])
        rn = np.linalg.norm(r, axis=1)
        rhat = r / rn[:, None]
        out += MU0_4PI * (3 * (rhat @ m)[:, None] * rhat - m) / rn[:, None] ** 3 * 1e9
    return out


def true_anomaly(ship: ShipModel, heading_deg: float, p_ship: np.ndarray) -> np.ndarray:
    """|B_earth + B_ship| - |B_earth| at ship-frame points: what the survey must find."""
    be = earth_field()
    h = math.radians(heading_deg)
    Rsn = np.array([[math.cos(h), math.sin(h), 0], [-math.sin(h), math.cos(h), 0], [0, 0, 1]])
    b = Rsn @ be
    bs = ship_frame_field(ship, heading_deg, p_ship)
    return np.linalg.norm(b + bs, axis=1) - np.linalg.norm(b)


def make_run(out: Path, *, vehicles=3, headings=(0.0, 180.0), seed=0, lane_spacing=3.0, depth_m=10.0,
             extent=(-40.0, 40.0), spacing=2.0, auv_speed=1.5, ship_speed=2.5, run_m=220.0,
             ship: ShipModel | None = None, with_reference=True, sensors: SensorModel | None = None,
             drop_streams=(), declination_in_meta=True, circle_s=45.0) -> dict:
    """Write a run directory (plan.json, ship.csv, vehicles/, reference.csv). Returns the truth."""
    out = Path(out)
    rng = np.random.default_rng(seed)
    ship = ship or ShipModel()
    names = [f"auv{i + 1}" for i in range(vehicles)]
    mid = (vehicles - 1) / 2
    half = run_m / 2
    # vehicles fly reciprocal to the ship; the lane of vehicle i is y = (i - mid) * spacing in
    # the ship frame (y to starboard). Successive passes turn around in a loop off the lane's end.
    paths = {}
    ship_rows = []
    passes = []
    grid = []
    vplans = {n: [] for n in names}
    # the formation's path for each pass, in NED
    segs = []
    for p, hd in enumerate(headings):
        h = math.radians(hd)
        auv_dir = np.array([math.cos(h + math.pi), math.sin(h + math.pi)])
        stbd = np.array([-math.sin(h), math.cos(h)])  # ship's starboard in NED (n, e)
        segs.append((p, hd, auv_dir, stbd))
    for i, name in enumerate(names):
        y = (i - mid) * lane_spacing
        wps, marks = [], {}
        for p, hd, auv_dir, stbd in segs:
            a = -half * auv_dir + y * stbd
            b = half * auv_dir + y * stbd
            if wps:
                # run on past the previous lane's end, then turn onto this lane well before it
                last = np.array(wps[-1])
                wps += [tuple(last + 25.0 * prev_dir), tuple(a - 70.0 * auv_dir)]
            else:
                wps.append(tuple(a - 70.0 * auv_dir))
            prev_dir = auv_dir
            marks[len(wps) - 1] = ("run_in", p, i)
            wps.append(tuple(a))
            marks[len(wps) - 1] = ("measure", p, i)
            wps.append(tuple(b))
            marks[len(wps) - 1] = ("run_out", p, i)
        wps.append(tuple(np.array(wps[-1]) + 80.0 * prev_dir))
        marks[len(wps) - 1] = ("recover", None, None)
        start = (np.array(wps[0]) + np.array([-60.0, 20.0 + 8 * i]))
        paths[name] = fly(tuple(start), wps, circle_s=circle_s, speed=auv_speed, seed=seed * 31 + i,
                          depth_m=depth_m, leg_marks=marks)
    # ship: over the gate when the formation centre crosses it, seconds early or late
    for p, hd, auv_dir, stbd in segs:
        crossings = []
        for name in names:
            pa = paths[name]
            along = pa.north * auv_dir[0] + pa.east * auv_dir[1]
            # this pass's window: from the run_in mark of pass p
            t_in = [lg[0] for lg in pa.legs if lg[1] == "measure" and lg[2] == p][0]
            sel = pa.t >= t_in
            k = np.flatnonzero(sel & (along >= 0))[0]
            crossings.append(pa.t[k])
        t_gate = float(np.mean(crossings)) + rng.normal(0, 2.0)
        h = math.radians(hd)
        u = np.array([math.cos(h), math.sin(h)])
        lo, hi = t_gate - 130.0, t_gate + 130.0
        if ship_rows:
            prev_gate = passes[-1]["t_gate"]
            lo = max(lo, 0.5 * (prev_gate + t_gate) + 0.5)
        tt = np.arange(lo, hi, 0.5)
        wob = 0.3 * np.sin(2 * math.pi * tt / 40.0)
        pos = (tt - t_gate)[:, None] * ship_speed * u[None, :] + wob[:, None] * np.array([-u[1], u[0]])
        hdg = hd + 0.8 * np.sin(2 * math.pi * tt / 60.0)
        if ship_rows:
            mid_t = 0.5 * (passes[-1]["t_gate"] + t_gate)
            pt, pn, pe, ph = ship_rows[-1]
            k = pt < mid_t
            ship_rows[-1] = (pt[k], pn[k], pe[k], ph[k])
        ship_rows.append((tt, pos[:, 0], pos[:, 1], np.mod(hdg, 360.0)))
        passes.append({"index": p, "heading_deg": hd, "t_gate": t_gate, "direction": "reciprocal"})
        rel = auv_speed + ship_speed
        for i, name in enumerate(names):
            y = (i - mid) * lane_spacing
            for x in np.arange(extent[0], extent[1] + 1e-9, spacing):
                grid.append({"pass": p, "lane": i, "vehicle": name, "x": float(x), "y": float(y),
                             "depth": depth_m, "t": t_gate - x / rel})
    st = np.concatenate([r[0] for r in ship_rows])
    sn = np.concatenate([r[1] for r in ship_rows])
    se = np.concatenate([r[2] for r in ship_rows])
    sh = np.concatenate([r[3] for r in ship_rows])

    def ship_at(t):
        # each pass's straight run; the ship is far away between passes
        n = np.full(np.shape(t), 1e5)
        e = np.full(np.shape(t), 1e5)
        hh = np.zeros(np.shape(t))
        for tt, pn, pe, ph in ship_rows:
            sel = (t >= tt[0]) & (t <= tt[-1])
            n[sel] = np.interp(t[sel], tt, pn)
            e[sel] = np.interp(t[sel], tt, pe)
            hh[sel] = np.interp(t[sel], tt, np.unwrap(ph, period=360.0))
        return n, e, hh

    def field(t, n, e, d):
        sn_, se_, sh_ = ship_at(t)
        out_ = np.zeros((t.size, 3))
        near = np.hypot(n - sn_, e - se_) < 5 * ship.length_m
        if near.any():
            # ship frame position per sample and back to NED
            h = np.radians(sh_[near])
            dn, de = n[near] - sn_[near], e[near] - se_[near]
            xs = dn * np.cos(h) + de * np.sin(h)
            ys = -dn * np.sin(h) + de * np.cos(h)
            pts = np.stack([xs, ys, d[near]], 1)
            # the ship's magnetisation follows its mean heading on the pass; field rotates with it
            bsn = np.zeros((pts.shape[0], 3))
            for hd in {round(float(x)) for x in headings}:
                sel = np.abs(((sh_[near] - hd + 180) % 360) - 180) < 10
                if not sel.any():
                    continue
                bs = ship_frame_field(ship, hd, pts[sel])
                hh = h[sel]
                bsn[sel, 0] = bs[:, 0] * np.cos(hh) - bs[:, 1] * np.sin(hh)
                bsn[sel, 1] = bs[:, 0] * np.sin(hh) + bs[:, 1] * np.cos(hh)
                bsn[sel, 2] = bs[:, 2]
            out_[near] = bsn
        return out_

    (out / "vehicles").mkdir(parents=True, exist_ok=True)
    beacons = fixed_beacons()
    bn = beacons["north_m"]
    logs = {}
    for i, name in enumerate(names):
        log = sensor_log(name, paths[name], seed=seed * 31 + i, sensors=sensors, beacons=beacons,
                         ship_field=field, declination_in_meta=declination_in_meta, drop_streams=drop_streams)
        write_vlog(out / "vehicles" / name, log)
        logs[name] = log
    write_csv(out / "ship.csv", {"t": st, "north_m": sn, "east_m": se, "heading_deg": sh})
    t_end = max(p.t[-1] for p in paths.values())
    if with_reference:
        tr = np.arange(0.0, t_end + 1.0, 1.0)
        write_csv(out / "reference.csv", {"t": tr, "b_total_nT": np.linalg.norm(earth_field()) + ambient_drift_nT(tr)
                                          + np.random.default_rng(seed).normal(0, 0.5, tr.size)})
    # plan.json
    vehicles_json = []
    for name in names:
        pa = paths[name]
        wps = []
        for (t0, leg, ps, lane) in pa.legs:
            k = min(np.searchsorted(pa.t, t0), pa.t.size - 1)
            wps.append({"t": float(pa.t[k]), "north": float(pa.north[k]), "east": float(pa.east[k]),
                        "depth": depth_m, "lat": ORIGIN.lat, "lon": ORIGIN.lon, "speed": auv_speed,
                        "leg": leg, "pass": ps, "lane": lane})
        wps.append({"t": float(pa.t[-1]), "north": float(pa.north[-1]), "east": float(pa.east[-1]),
                    "depth": depth_m, "lat": ORIGIN.lat, "lon": ORIGIN.lon, "speed": 0.0,
                    "leg": "recover", "pass": None, "lane": None})
        vehicles_json.append({"name": name, "waypoints": wps})
    track = [[float(t), float(n), float(e), float(h)] for t, n, e, h in zip(st[::10], sn[::10], se[::10], sh[::10])]
    plan = {"format": "fleetplan.plan/1", "epoch": EPOCH.isoformat().replace("+00:00", "Z"),
            "origin": ORIGIN.to_json(),
            "ship": {"track": track, "length_m": ship.length_m, "beam_m": ship.beam_m, "draft_m": ship.draft_m},
            "passes": passes, "vehicles": vehicles_json, "grid": grid,
            "summary": {"duration_s": float(t_end)},
            "survey": {"depth_m": depth_m, "lane_spacing_m": lane_spacing, "sample_spacing_m": spacing,
                       "position_tolerance_m": 1.0, "depth_tolerance_m": 1.0, "extent_m": list(extent)}}
    (out / "plan.json").write_text(json.dumps(plan, indent=1))
    (out / "summary.json").write_text(json.dumps({"sim_s": float(t_end), "synthetic": True}))
    return {"paths": paths, "ship": ship, "logs": logs, "passes": passes, "grid": grid}
