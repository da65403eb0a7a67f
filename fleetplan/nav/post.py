"""Post-processing navigation: the paper's 12-state EKF (eq. 22-30) grown into a smoother.

With the whole record in hand we can do what the on-board filter could not:
- estimate slow unknowns as states: the range scale (assumed / true sound speed: every
  reported range is this times the geometric one), the water current (north, east), a compass bias (with declination error folded in),
  gyro biases, the accelerometer offsets of eq. 22 and a scale on the RPM-derived speed;
- reject outliers with every measurement in view: smooth, compute range residuals against the
  smoothed track, re-weight with a robust (MAD) noise estimate and drop ranges beyond k sigma,
  then smooth again until the set of accepted ranges stops changing;
- smooth with Rauch-Tung-Striebel, so every estimate uses data from before and after it.

Two process models share one EKF/RTS engine:
- `ins` (IMU present): eq. 28 with the IMU as control input, gravity added because `imu.csv`
  holds specific force (the paper's eq. 25 has none), gyro biases subtracted;
- `kinematic` (no IMU): eq. 14-19 (position driven by speed along heading) plus current, turn
  rate and vertical speed.
Without ranges the same filter dead-reckons (reported, with its growing uncertainty).

The filter steps on a fixed time grid (`dt_s`); every measurement keeps its own time through a
first-order correction p(t) = p_k + v_k (t - t_k), so a 4 Hz grid costs no accuracy. Range
replies follow fleetplan.nav.ranging's convention: `t` is the reception time (or the send time
when meta.json says `"range_time": "send"`), the reported range is the mean of the two legs,
i.e. the distance at the reply time t -/+ r/c, where the transponder is looked up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fleetplan.vlog import VehicleLog

G_MPS2 = 9.80665
DEFAULT_SOUND_SPEED_MPS = 1480.0


@dataclass(frozen=True)
class PostNavConfig:
    dt_s: float = 0.5                   # filter grid; measurements keep their own times
    range_sigma_m: float = 0.25        # first pass; later passes use the robust estimate
    depth_sigma_m: float = 0.05
    speed_sigma_mps: float = 0.08
    attitude_sigma_deg: float = 0.5
    compass_sigma_deg: float = 2.0
    vel_heading_sigma_deg: float = 4.0  # sideslip/crab: water velocity is nearly along the hull
    gps_sigma_m: float = 3.0
    accel_noise: float = 0.05           # m/s^2 per sqrt(Hz): IMU noise plus unmodelled motion
    gyro_noise: float = 0.005           # rad/s per sqrt(Hz)
    outlier_k: float = 4.0
    first_pass_gate: float = 8.0        # sigma; gross outliers before the robust passes
    iterations: int = 3
    min_speed_for_heading_mps: float = 0.3


@dataclass(frozen=True, eq=False)
class PostNav:
    columns: dict[str, np.ndarray]
    report: dict = field(default_factory=dict)


def smooth_log(log: VehicleLog, config: PostNavConfig | None = None) -> dict[str, np.ndarray]:
    """Smoothed navigation of one vehicle log: t, north_m, east_m, depth_m, heading_deg, std, extras."""
    return smooth(log, config).columns


# ----------------------------------------------------------------------------- inputs

def declination_for(log: VehicleLog) -> tuple[float, str]:
    if log.declination_deg is not None:
        return float(log.declination_deg), "meta.json"
    try:
        from fleetplan.geomag import declination_deg
        return declination_deg(log.origin.lat, log.origin.lon, log.epoch), "IGRF"
    except Exception:  # noqa: BLE001 - no model available: say so and use 0
        return 0.0, "none (no model)"


def stream_gaps(t: np.ndarray, min_gap_s: float = 1.0, factor: float = 5.0) -> list[list[float]]:
    t = np.asarray(t, float)
    if t.size < 2:
        return []
    dt = np.diff(t)
    med = float(np.median(dt[dt > 0])) if (dt > 0).any() else 1.0
    idx = np.flatnonzero(dt > max(min_gap_s, factor * med))
    return [[float(t[i]), float(t[i + 1])] for i in idx]


@dataclass
class _Inputs:
    t: np.ndarray
    imu: np.ndarray | None          # (K, 6) mean specific force and rate over [t_k, t_k+1)
    imu_ok: np.ndarray | None       # (K,) bool
    depth: np.ndarray
    depth_ok: np.ndarray
    att: np.ndarray                 # (K, 2) roll, pitch (rad)
    att_ok: np.ndarray
    heading: np.ndarray             # true heading from compass (rad, unwrapped)
    heading_ok: np.ndarray
    speed: np.ndarray
    speed_ok: np.ndarray
    gps: np.ndarray                 # (K, 2)
    gps_ok: np.ndarray
    # ranges, sorted by step
    r_step: np.ndarray
    r_dt: np.ndarray
    r_val: np.ndarray
    r_b: np.ndarray                 # (M, 3) transponder at the reply time
    r_beacon: np.ndarray            # names
    r_ptr: np.ndarray               # (K+1,) slice bounds per step


def _at_grid(t_grid: np.ndarray, ts: np.ndarray, vals: np.ndarray, angle: bool = False):
    """Interpolated values at the grid steps nearest each sample (each sample used once)."""
    K = t_grid.size
    val = np.zeros((K,) + vals.shape[1:])
    ok = np.zeros(K, bool)
    if ts.size == 0:
        return val, ok
    dt = t_grid[1] - t_grid[0] if K > 1 else 1.0
    k = np.clip(np.rint((ts - t_grid[0]) / dt).astype(int), 0, K - 1)
    near = np.abs(t_grid[k] - ts) <= dt  # samples beyond the grid ends are dropped
    ok[k[near]] = True
    v = np.unwrap(vals, axis=0) if angle else vals
    if ts.size == 1:
        val[:] = v[0]
    elif v.ndim == 1:
        val = np.interp(t_grid, ts, v)
    else:
        val = np.stack([np.interp(t_grid, ts, v[:, j]) for j in range(v.shape[1])], axis=1)
    return val, ok


def _inputs(log: VehicleLog, cfg: PostNavConfig, decl_rad: float) -> tuple[_Inputs, dict]:
    s = log.streams
    spans = [(s[n]["t"][0], s[n]["t"][-1]) for n in ("imu", "compass", "depth", "speed", "ranges", "attitude", "gps")
             if log.has(n)]
    if not spans:
        raise ValueError("no navigation streams")
    t0 = min(a for a, _ in spans)
    t1 = max(b for _, b in spans)
    K = max(int(math.floor((t1 - t0) / cfg.dt_s)) + 1, 2)
    tg = t0 + cfg.dt_s * np.arange(K)
    note: dict = {}

    imu = imu_ok = None
    if log.has("imu"):
        ti = s["imu"]["t"]
        j = np.clip(np.floor((ti - t0) / cfg.dt_s).astype(int), 0, K - 1)
        cnt = np.bincount(j, minlength=K).astype(float)
        imu = np.stack([np.bincount(j, weights=s["imu"][c], minlength=K) for c in ("ax", "ay", "az", "wx", "wy", "wz")], 1)
        imu_ok = cnt > 0
        imu[imu_ok] /= cnt[imu_ok, None]
        # hold the last value across empty intervals (reported as gaps; process noise is raised)
        last = np.maximum.accumulate(np.where(imu_ok, np.arange(K), 0))
        first = int(np.argmax(imu_ok)) if imu_ok.any() else 0
        last[:first] = first
        imu = imu[last]

    def grid(name, cols, angle=False):
        if not log.has(name):
            return np.zeros((K, len(cols)) if len(cols) > 1 else K), np.zeros(K, bool)
        tab = s[name]
        vals = np.stack([tab[c] for c in cols], 1) if len(cols) > 1 else tab[cols[0]]
        return _at_grid(tg, tab["t"], vals, angle)

    depth, depth_ok = grid("depth", ("depth_m",))
    att, att_ok = grid("attitude", ("roll_deg", "pitch_deg"))
    att = np.radians(att)
    if log.has("compass"):
        hd = np.radians(s["compass"]["heading_deg"]) + decl_rad
        heading, heading_ok = _at_grid(tg, s["compass"]["t"], hd, angle=True)
    else:
        heading, heading_ok = np.zeros(K), np.zeros(K, bool)
    speed, speed_ok = grid("speed", ("speed_mps",))
    gps = np.zeros((K, 2))
    gps_ok = np.zeros(K, bool)
    if log.has("gps"):
        from fleetplan.geodesy import geodetic_to_ned
        n, e, _ = geodetic_to_ned(s["gps"]["lat"], s["gps"]["lon"], log.origin)
        gps, gps_ok = _at_grid(tg, s["gps"]["t"], np.stack([n, e], 1))

    # ranges
    if log.has("ranges") and "beacons" in s and len(s["beacons"]["t"]):
        rt = s["ranges"]["t"]
        rv = s["ranges"]["range_m"]
        rb = s["ranges"]["beacon"].astype(str)
        c = log.sound_speed_mps or DEFAULT_SOUND_SPEED_MPS
        stamp = str(log.meta_extra.get("range_time", "receive"))
        t_reply = rt - rv / c if stamp == "receive" else rt + rv / c
        known = set(s["beacons"]["beacon"].astype(str))
        unknown = sorted(set(rb) - known)
        if unknown:
            note["ranges_to_unknown_beacons"] = unknown
        keep = np.isin(rb, list(known)) & (rv > 0)
        rt, rv, rb, t_reply = rt[keep], rv[keep], rb[keep], t_reply[keep]
        bpos = np.zeros((rt.size, 3))
        btab = _smoothed_beacons(s["beacons"])
        for name in sorted(set(rb)):
            sel = rb == name
            bpos[sel] = np.stack(_beacon_at(btab, name, t_reply[sel]), 1)
        k = np.clip(np.rint((t_reply - t0) / cfg.dt_s).astype(int), 0, K - 1)
        order = np.argsort(k, kind="stable")
        k, rv, rb, bpos, t_reply = k[order], rv[order], rb[order], bpos[order], t_reply[order]
        r_dt = t_reply - tg[k]
        ptr = np.searchsorted(k, np.arange(K + 1))
    else:
        if log.has("ranges"):
            note["ranges_without_beacons"] = True
        k = np.zeros(0, int)
        r_dt = rv = np.zeros(0)
        rb = np.zeros(0, str)
        bpos = np.zeros((0, 3))
        ptr = np.zeros(K + 1, int)
    inp = _Inputs(tg, imu, imu_ok, depth, depth_ok, att, att_ok, heading, heading_ok, speed, speed_ok,
                  gps, gps_ok, k, r_dt, rv, bpos, rb, ptr)
    return inp, note


def _smoothed_beacons(tab: dict) -> dict:
    """Moving (ship-borne) transponders come from the ship's GPS reports: average their noise."""
    from fleetplan.lowpass import smooth_positions

    out = {k: np.asarray(v).copy() for k, v in tab.items()}
    names = out["beacon"].astype(str)
    for name in set(names):
        sel = np.flatnonzero(names == name)
        if sel.size < 5:
            continue
        order = sel[np.argsort(out["t"][sel], kind="stable")]
        t = out["t"][order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        order, t = order[keep], t[keep]
        for c in ("north_m", "east_m", "depth_m"):
            out[c][order] = smooth_positions(t, out[c][order], 40.0)
    return out


def _beacon_at(tab: dict, name: str, t):
    sel = tab["beacon"].astype(str) == name
    bt = tab["t"][sel]
    order = np.argsort(bt, kind="stable")
    cols = [tab[c][sel][order] for c in ("north_m", "east_m", "depth_m")]
    if sel.sum() == 1:
        return tuple(np.full(np.shape(t), c[0]) for c in cols)
    return tuple(np.interp(t, bt[order], c) for c in cols)


# ----------------------------------------------------------------------------- models

def _rot_stack(phi, theta, psi) -> np.ndarray:
    """Body -> NED (eq. 26) and its partials wrt roll, pitch, heading: one (4, 3, 3) array."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf],
         [sp * ct, cp * cf + sp * st * sf, -cp * sf + sp * st * cf],
         [-st, ct * sf, ct * cf]],
        [[0.0, sp * sf + cp * st * cf, sp * cf - cp * st * sf],
         [0.0, -cp * sf + sp * st * cf, -cp * cf - sp * st * sf],
         [0.0, ct * cf, -ct * sf]],
        [[-cp * st, cp * ct * sf, cp * ct * cf],
         [-sp * st, sp * ct * sf, sp * ct * cf],
         [-ct, -st * sf, -st * cf]],
        [[-sp * ct, -cp * cf - sp * st * sf, cp * sf - sp * st * cf],
         [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf],
         [0.0, 0.0, 0.0]]])


def _euler_stack(phi, theta) -> np.ndarray:
    """eq. 24 (its first row corrected to [1, sin(phi)tan(theta), cos(phi)tan(theta)]) and its
    partials wrt roll and pitch: one (3, 3, 3) array."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct = math.cos(theta)
    ct = math.copysign(max(abs(ct), 1e-3), ct)
    tt = math.sin(theta) / ct
    sec = 1.0 / ct
    return np.array([
        [[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf * sec, cf * sec]],
        [[0.0, cf * tt, -sf * tt], [0.0, -sf, -cf], [0.0, cf * sec, -sf * sec]],
        [[0.0, sf * sec * sec, cf * sec * sec], [0.0, 0.0, 0.0], [0.0, sf * tt * sec, cf * tt * sec]]])


class _Ins:
    """eq. 22 + [gyro bias(3), compass bias, kappa, current N, E, speed scale]."""
    name = "ins"
    N = 20
    P, V, EUL, ACC, GYR, BC, KR, CUR, KS = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15), 15, 16, slice(17, 19), 19
    PSI = 8
    angles = (6, 7, 8)

    def __init__(self, cfg: PostNavConfig, inp: _Inputs):
        self.cfg, self.inp = cfg, inp
        dt = cfg.dt_s
        q = np.zeros(self.N)
        q[3:6] = cfg.accel_noise ** 2 * dt
        q[0:3] = (0.02 ** 2) * dt
        q[6:9] = cfg.gyro_noise ** 2 * dt
        q[9:12] = (1e-3) ** 2 * dt
        q[12:15] = (2e-5) ** 2 * dt
        q[15] = math.radians(0.002) ** 2 * dt
        q[16] = 1e-6 ** 2 * dt
        q[17:19] = (2e-3) ** 2 * dt
        q[19] = 1e-5 ** 2 * dt
        self.q = q
        self.q_gap = q.copy()
        self.q_gap[3:6] *= 400.0
        self.q_gap[6:9] *= 400.0
        self.F0 = np.eye(self.N)
        self.F0[0:3, 3:6] += dt * np.eye(3)

    def x0(self, n, e, d, psi, s):
        x = np.zeros(self.N)
        x[0:3] = (n, e, d)
        x[3] = s * math.cos(psi)
        x[4] = s * math.sin(psi)
        x[8] = psi
        x[16] = 1.0
        x[19] = 1.0
        return x

    def p0(self, pos_sigma, no_ranges):
        p = np.zeros(self.N)
        p[0:2] = pos_sigma ** 2
        p[2] = 1.0
        p[3:6] = 1.0
        p[6:8] = math.radians(3) ** 2
        p[8] = math.radians(20) ** 2
        p[9:12] = 0.05 ** 2
        p[12:15] = 0.002 ** 2
        p[15] = math.radians(5) ** 2
        p[16] = 0.02 ** 2 if not no_ranges else 1e-12
        p[17:19] = 0.3 ** 2 if not no_ranges else 1e-12
        p[19] = 0.1 ** 2 if not no_ranges else 1e-12
        return np.diag(p)

    def predict(self, x, k):
        dt = self.cfg.dt_s
        u = self.inp.imu[k]
        Rs = _rot_stack(x[6], x[7], x[8])
        Ws = _euler_stack(x[6], x[7])
        f = u[0:3] + x[9:12]
        w = u[3:6] - x[12:15]
        Rf = Rs @ f                            # R f and its partials, (4, 3)
        Ww = Ws @ w
        acc = Rf[0].copy()
        acc[2] += G_MPS2                      # specific force -> acceleration
        xn = x.copy()
        xn[0:3] = x[0:3] + dt * x[3:6] + 0.5 * dt * dt * acc
        xn[3:6] = x[3:6] + dt * acc            # eq. 25, 28
        xn[6:9] = x[6:9] + dt * Ww[0]          # eq. 23, 28
        F = self.F0.copy()
        F[3:6, 6:9] = dt * Rf[1:4].T
        F[3:6, 9:12] = dt * Rs[0]
        F[0:3, 6:12] = 0.5 * dt * F[3:6, 6:12]
        F[6:9, 6] += dt * Ww[1]
        F[6:9, 7] += dt * Ww[2]
        F[6:9, 12:15] = -dt * Ws[0]
        q = self.q if self.inp.imu_ok[k] else self.q_gap
        return xn, F, q

    def water_vel(self, x):
        return x[3] - x[17], x[4] - x[18], x[5]

    def vel(self, x):
        return x[3:6]

    def measure(self, x, k, rows):
        inp, cfg = self.inp, self.cfg
        if inp.att_ok[k]:
            rows.append((inp.att[k, 0] - x[6], {6: 1.0}, math.radians(cfg.attitude_sigma_deg) ** 2, 0))
            rows.append((inp.att[k, 1] - x[7], {7: 1.0}, math.radians(cfg.attitude_sigma_deg) ** 2, 0))
        if inp.heading_ok[k]:
            rows.append((_wrap(inp.heading[k] - x[8] - x[15]), {8: 1.0, 15: 1.0},
                         math.radians(cfg.compass_sigma_deg) ** 2, 0))
        wn, we, wd = self.water_vel(x)
        sw = math.sqrt(wn * wn + we * we + wd * wd)
        if inp.speed_ok[k] and sw > 1e-3:
            ks = x[19]
            rows.append((inp.speed[k] - ks * sw,
                         {3: ks * wn / sw, 4: ks * we / sw, 5: ks * wd / sw, 17: -ks * wn / sw,
                          18: -ks * we / sw, 19: sw}, cfg.speed_sigma_mps ** 2, 0))
        sh2 = wn * wn + we * we
        if sh2 > cfg.min_speed_for_heading_mps ** 2 and (not inp.speed_ok[k] or inp.speed[k] > cfg.min_speed_for_heading_mps):
            # eq. 30, last row: the water-relative velocity points along the heading
            pred = math.atan2(we, wn)
            rows.append((_wrap(x[8] - pred),
                         {3: -we / sh2, 4: wn / sh2, 17: we / sh2, 18: -wn / sh2, 8: -1.0},
                         math.radians(cfg.vel_heading_sigma_deg) ** 2, 0))


class _Kin:
    """eq. 14-19 + [depth rate, turn rate, compass bias, kappa, current N, E, speed scale]."""
    name = "kinematic"
    N = 12
    PSI = 5
    angles = (5,)

    def __init__(self, cfg: PostNavConfig, inp: _Inputs):
        self.cfg, self.inp = cfg, inp
        dt = cfg.dt_s
        q = np.zeros(self.N)
        q[0:2] = 0.03 ** 2 * dt      # sideslip and unmodelled accelerations
        q[2] = 0.01 ** 2 * dt
        q[3] = 0.03 ** 2 * dt
        q[4] = 0.05 ** 2 * dt
        q[5] = math.radians(0.2) ** 2 * dt
        q[6] = math.radians(1.0) ** 2 * dt
        q[7] = math.radians(0.002) ** 2 * dt
        q[8] = 1e-6 ** 2 * dt
        q[9:11] = (2e-3) ** 2 * dt
        q[11] = 1e-5 ** 2 * dt
        self.q = q

    def x0(self, n, e, d, psi, s):
        x = np.zeros(self.N)
        x[0:3] = (n, e, d)
        x[4] = s
        x[5] = psi
        x[8] = 1.0
        x[11] = 1.0
        return x

    def p0(self, pos_sigma, no_ranges):
        p = np.zeros(self.N)
        p[0:2] = pos_sigma ** 2
        p[2] = 1.0
        p[3] = 0.3 ** 2
        p[4] = 1.0
        p[5] = math.radians(20) ** 2
        p[6] = math.radians(5) ** 2
        p[7] = math.radians(5) ** 2
        p[8] = 0.02 ** 2 if not no_ranges else 1e-12
        p[9:11] = 0.3 ** 2 if not no_ranges else 1e-12
        p[11] = 0.1 ** 2 if not no_ranges else 1e-12
        return np.diag(p)

    def predict(self, x, k):
        dt = self.cfg.dt_s
        s, psi = x[4], x[5]
        c, sn = math.cos(psi), math.sin(psi)
        xn = x.copy()
        xn[0] = x[0] + dt * (s * c + x[9])     # eq. 14, 19
        xn[1] = x[1] + dt * (s * sn + x[10])   # eq. 15, 19
        xn[2] = x[2] + dt * x[3]
        xn[5] = x[5] + dt * x[6]
        F = np.eye(self.N)
        F[0, 4] = dt * c
        F[0, 5] = -dt * s * sn
        F[0, 9] = dt
        F[1, 4] = dt * sn
        F[1, 5] = dt * s * c
        F[1, 10] = dt
        F[2, 3] = dt
        F[5, 6] = dt
        return xn, F, self.q

    def vel(self, x):
        s, psi = x[4], x[5]
        return np.array([s * math.cos(psi) + x[9], s * math.sin(psi) + x[10], x[3]])

    def measure(self, x, k, rows):
        inp, cfg = self.inp, self.cfg
        if inp.heading_ok[k]:
            rows.append((_wrap(inp.heading[k] - x[5] - x[7]), {5: 1.0, 7: 1.0},
                         math.radians(cfg.compass_sigma_deg) ** 2, 0))
        if inp.speed_ok[k]:
            rows.append((inp.speed[k] - x[11] * x[4], {4: x[11], 11: x[4]}, cfg.speed_sigma_mps ** 2, 0))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


# ----------------------------------------------------------------------------- engine

def _position_rows(model, x, k, rows, range_sigma2, use_mask):
    inp, cfg = model.inp, model.cfg
    if inp.depth_ok[k]:
        rows.append((inp.depth[k] - x[2], {2: 1.0}, cfg.depth_sigma_m ** 2, 0))
    if inp.gps_ok[k]:
        rows.append((inp.gps[k, 0] - x[0], {0: 1.0}, cfg.gps_sigma_m ** 2, 0))
        rows.append((inp.gps[k, 1] - x[1], {1: 1.0}, cfg.gps_sigma_m ** 2, 0))
    a, b = inp.r_ptr[k], inp.r_ptr[k + 1]
    if a == b:
        return
    v = model.vel(x)
    kr_i = 16 if model.name == "ins" else 8
    kr = x[kr_i]
    for i in range(a, b):
        if not use_mask[i]:
            continue
        dtm = inp.r_dt[i]
        d = x[0:3] + v * dtm - inp.r_b[i]
        rho = math.sqrt(d @ d) or 1e-6
        u = d / rho
        h = {0: kr * u[0], 1: kr * u[1], 2: kr * u[2], kr_i: rho}
        if model.name == "ins":
            h[3], h[4], h[5] = kr * u[0] * dtm, kr * u[1] * dtm, kr * u[2] * dtm
        rows.append((inp.r_val[i] - kr * rho, h, range_sigma2[i], i + 1))


def _run(model, x0, P0, range_sigma2, use_mask, gate):
    """Forward EKF (eq. 6-13) then RTS smoother; returns smoothed states, std, range residual flags."""
    inp = model.inp
    K, N = inp.t.size, model.N
    xf = np.empty((K, N))
    Pf = np.empty((K, N, N))
    xp = np.empty((K, N))
    Pp = np.empty((K, N, N))
    Fs = np.empty((K, N, N))
    gated = np.zeros(inp.r_val.size, bool)
    x, P = x0.copy(), P0.copy()
    xp[0], Pp[0] = x, P
    rows: list = []
    # no gate while the filter converges from its first fix (its covariance is not yet to be trusted)
    gate_from = int(60.0 / model.cfg.dt_s)
    streak = 0
    for k in range(K):
        if k:
            xn, F, q = model.predict(x, k - 1)
            Fs[k - 1] = F
            P = F @ P @ F.T
            P[np.diag_indices(N)] += q
            x = xn
            xp[k], Pp[k] = x, P
        rows.clear()
        model.measure(x, k, rows)
        _position_rows(model, x, k, rows, range_sigma2, use_mask)
        if rows:
            # sequential scalar updates (R is diagonal): the same as one batch update, without
            # small-matrix inversions; residuals are carried to the current state linearly
            x_lin = x
            x = x.copy()
            n_rng = 0
            n_bad = 0
            for res, hd, var, rid in rows:
                idx = list(hd)
                hv = np.fromiter(hd.values(), float, len(idx))
                res = res - float(hv @ (x[idx] - x_lin[idx]))
                PHt = P[:, idx] @ hv
                sv = float(hv @ PHt[idx]) + var
                if rid:
                    n_rng += 1
                    if gate is not None and k >= gate_from and streak < 8 and abs(res) > gate * math.sqrt(sv):
                        gated[rid - 1] = True
                        n_bad += 1
                        continue
                Kg = PHt / sv
                x += Kg * res
                P = P - np.outer(Kg, PHt)
            if n_rng:
                # a run of rejections means the filter, not the ranges, is wrong: accept again
                streak = streak + n_bad if n_bad == n_rng else 0
            P = 0.5 * (P + P.T)
        xf[k], Pf[k] = x, P
    # Rauch-Tung-Striebel: the gains need no backward information, so solve them in batches
    xs = xf.copy()
    Ps_diag = np.empty((K, N))
    Ps = Pf[K - 1].copy()
    Ps_diag[K - 1] = np.diag(Ps)
    chunk = 2048
    for hi in range(K - 1, 0, -chunk):
        lo = max(hi - chunk, 0)
        # C_k' = Pp[k+1]^-1 F_k Pf[k]  for k in [lo, hi)
        Ct = np.linalg.solve(Pp[lo + 1:hi + 1], Fs[lo:hi] @ Pf[lo:hi])
        for k in range(hi - 1, lo - 1, -1):
            C = Ct[k - lo].T
            xs[k] = xf[k] + C @ (xs[k + 1] - xp[k + 1])
            Ps = Pf[k] + C @ (Ps - Pp[k + 1]) @ Ct[k - lo]
            Ps_diag[k] = np.diag(Ps)
    return xs, np.sqrt(np.maximum(Ps_diag, 0.0)), gated


def _reject_compass(model, inp, xs, all_ok, cfg, report) -> bool:
    """Robust re-weighting of the compass against the smoothed heading; True when the set changed."""
    if not all_ok.any():
        return False
    bc_i = 15 if model.name == "ins" else 7
    c_i = 17 if model.name == "ins" else 9
    # the reference is the direction of motion through the water from the smoothed track
    # (which the ranges fix), not the smoothed heading (which the deflected compass pulls)
    dt = inp.t[1] - inp.t[0]
    w = max(1, int(round(2.0 / dt)))
    vn = np.zeros(len(inp.t))
    ve = np.zeros(len(inp.t))
    vn[w:-w] = (xs[2 * w:, 0] - xs[:-2 * w, 0]) / (2 * w * dt)
    ve[w:-w] = (xs[2 * w:, 1] - xs[:-2 * w, 1]) / (2 * w * dt)
    wn, we = vn - xs[:, c_i], ve - xs[:, c_i + 1]
    moving = np.hypot(wn, we) > cfg.min_speed_for_heading_mps
    moving[:w] = moving[-w:] = False
    ref = np.where(moving, np.arctan2(we, wn), xs[:, model.PSI])
    res = (inp.heading - ref - xs[:, bc_i] + np.pi) % (2 * np.pi) - np.pi
    r = res[all_ok]
    med = float(np.median(r))
    sig = max(1.4826 * float(np.median(np.abs(r - med))), math.radians(0.5))
    ok = all_ok & ((np.abs(res - med) <= max(cfg.outlier_k * sig, math.radians(3.0))) | ~moving)
    changed = np.count_nonzero(ok != inp.heading_ok) > max(2, all_ok.sum() // 500)
    inp.heading_ok[:] = ok
    report["compass"] = {"count": int(all_ok.sum()), "rejected": int((all_ok & ~ok).sum()),
                         "residual_sigma_deg": math.degrees(sig)}
    return changed


def _range_residuals(model, xs):
    inp = model.inp
    if inp.r_val.size == 0:
        return np.zeros(0)
    k = inp.r_step
    kr_i = 16 if model.name == "ins" else 8
    v = np.array([model.vel(xs[j]) for j in range(xs.shape[0])]) if model.name != "ins" else xs[:, 3:6]
    p = xs[k, 0:3] + v[k] * inp.r_dt[:, None]
    rho = np.linalg.norm(p - inp.r_b, axis=1)
    return inp.r_val - xs[k, kr_i] * rho


def _initial_fix(inp: _Inputs, depth0: float):
    """Least-squares horizontal fix from the first replies (vehicle assumed still over ~10 s)."""
    if inp.r_val.size == 0:
        return None
    t_rel = inp.t[inp.r_step] - inp.t[inp.r_step[0]]
    sel = t_rel <= 10.0
    if len(set(inp.r_beacon[sel])) < 3:
        sel = t_rel <= 60.0
    if len(set(inp.r_beacon[sel])) < 3:
        return None
    r, b = inp.r_val[sel], inp.r_b[sel]
    p = b[:, :2].mean(0) + np.array([1.0, 1.0])
    for _ in range(20):
        d = np.column_stack([p - b[:, :2], depth0 - b[:, 2]])
        rho = np.linalg.norm(d, axis=1) + 1e-9
        J = d[:, :2] / rho[:, None]
        step, *_ = np.linalg.lstsq(J, r - rho, rcond=None)
        p = p + step
        if np.abs(step).sum() < 1e-4:
            break
    return float(p[0]), float(p[1])


def smooth(log: VehicleLog, config: PostNavConfig | None = None) -> PostNav:
    """Smoother with its report: the model used, gaps, outliers, estimated biases."""
    cfg = config or PostNavConfig()
    decl_deg, decl_src = declination_for(log)
    inp, note = _inputs(log, cfg, math.radians(decl_deg))
    report: dict = {"vehicle": log.vehicle, "declination_deg": decl_deg, "declination_source": decl_src, **note}
    present = [n for n in ("imu", "compass", "attitude", "depth", "speed", "ranges", "beacons", "gps") if log.has(n)]
    report["streams"] = present
    report["missing_streams"] = [n for n in ("imu", "compass", "attitude", "depth", "speed", "ranges") if n not in present]
    # replies come in bursts (one per transponder per ping): look for gaps between pings
    def times(n):
        t = log.streams[n]["t"]
        return np.unique(np.round(t)) if n == "ranges" else t
    # GPS fixes come only at the surface: their absence underwater is not a gap
    report["gaps"] = {n: g for n in present if n not in ("beacons", "gps") and (g := stream_gaps(times(n)))}
    model = _Ins(cfg, inp) if inp.imu is not None else _Kin(cfg, inp)
    no_ranges = inp.r_val.size == 0
    report["model"] = model.name
    if no_ranges:
        report["mode"] = "dead reckoning (no ranges)"
    depth0 = float(inp.depth[int(np.argmax(inp.depth_ok))]) if inp.depth_ok.any() else 0.0
    psi0 = float(inp.heading[int(np.argmax(inp.heading_ok))]) if inp.heading_ok.any() else 0.0
    s0 = float(inp.speed[int(np.argmax(inp.speed_ok))]) if inp.speed_ok.any() else 0.0
    fix = _initial_fix(inp, depth0)
    pos_sigma = 30.0
    if fix is None and inp.gps_ok.any():
        i = int(np.argmax(inp.gps_ok))
        fix, pos_sigma = (float(inp.gps[i, 0]), float(inp.gps[i, 1])), cfg.gps_sigma_m
    if fix is None and log.has("nav"):
        fix, pos_sigma = (float(log.streams["nav"]["north_m"][0]), float(log.streams["nav"]["east_m"][0])), 5.0
    if fix is None:
        fix, pos_sigma = (0.0, 0.0), (5.0 if no_ranges else 100.0)
        report["initial_position"] = "unknown: started at the origin"
    x0 = model.x0(fix[0], fix[1], depth0, psi0, s0)
    P0 = model.p0(pos_sigma, no_ranges)
    M = inp.r_val.size
    use = np.ones(M, bool)
    sigma2 = np.full(M, cfg.range_sigma_m ** 2)
    gate = cfg.first_pass_gate
    xs = std = None
    iters = 0
    robust_sigma = cfg.range_sigma_m
    heading_all_ok = inp.heading_ok.copy()
    for it in range(max(cfg.iterations, 1)):
        iters = it + 1
        xs, std, gated = _run(model, x0, P0, sigma2, use, gate)
        # the compass deviates near steel (the paper saw +-10 deg passing a piling): drop
        # headings that disagree with the smoothed track by more than k robust sigmas
        compass_changed = _reject_compass(model, inp, xs, heading_all_ok, cfg, report)
        if no_ranges:
            if compass_changed and it + 1 < cfg.iterations:
                continue
            break
        res = _range_residuals(model, xs)
        ok = use & ~gated
        if ok.sum() < 5:
            break
        med = float(np.median(res[ok]))
        mad = 1.4826 * float(np.median(np.abs(res[ok] - med)))
        robust_sigma = max(mad, 0.02)
        new_use = np.abs(res - med) <= cfg.outlier_k * robust_sigma
        if new_use.mean() < 0.7 and not report.get("restarted"):
            # most replies disagree with the track: the pass diverged, not the ranges. Start
            # again without gating from the first fix, with every range
            report["restarted"] = True
            use = np.ones(M, bool)
            sigma2 = np.full(M, cfg.range_sigma_m ** 2)
            x0, P0, gate = model.x0(fix[0], fix[1], depth0, psi0, s0), model.p0(pos_sigma, no_ranges), None
            continue
        sigma2 = np.full(M, robust_sigma ** 2)
        # restart from the smoothed start: the second pass needs no large initial uncertainty
        x0 = xs[0].copy()
        P0 = np.diag(np.maximum(std[0] ** 2, 1e-10)) * 4.0
        gate = None
        if it > 0 and np.count_nonzero(new_use != use) <= max(2, M // 500):
            use = new_use
            break
        use = new_use
    res = _range_residuals(model, xs)
    cols = _columns(model, inp, xs, std)
    if M:
        report["ranges"] = {"count": int(M), "rejected": int((~use).sum()),
                            "residual_sigma_m": robust_sigma,
                            "residual_rms_accepted_m": float(np.sqrt(np.mean(res[use] ** 2))) if use.any() else None,
                            "by_beacon": {str(b): int((inp.r_beacon == b).sum()) for b in sorted(set(inp.r_beacon))}}
    report["iterations"] = iters
    kr_i = 16 if model.name == "ins" else 8
    c_i = 17 if model.name == "ins" else 9
    bc_i = 15 if model.name == "ins" else 7
    ks_i = 19 if model.name == "ins" else 11
    mid = len(inp.t) // 2
    report["estimates"] = {"range_scale": float(xs[mid, kr_i]),
                           # reported = (assumed / true sound speed) x geometric range
                           "sound_speed_mps": float((log.sound_speed_mps or DEFAULT_SOUND_SPEED_MPS) / xs[mid, kr_i]),
                           "current_north_mps": float(xs[mid, c_i]), "current_east_mps": float(xs[mid, c_i + 1]),
                           "compass_bias_deg": float(math.degrees(xs[mid, bc_i])),
                           "speed_scale": float(xs[mid, ks_i])}
    if model.name == "ins":
        report["estimates"]["gyro_bias_rps"] = [float(v) for v in xs[mid, 12:15]]
        report["estimates"]["accel_offset_mps2"] = [float(v) for v in xs[mid, 9:12]]
    report["t_span"] = [float(inp.t[0]), float(inp.t[-1])]
    return PostNav(cols, report)


def _columns(model, inp, xs, std):
    psi_i = model.PSI
    out = {"t": inp.t.copy(), "north_m": xs[:, 0].copy(), "east_m": xs[:, 1].copy(), "depth_m": xs[:, 2].copy(),
           "heading_deg": np.mod(np.degrees(xs[:, psi_i]), 360.0),
           "north_std_m": std[:, 0], "east_std_m": std[:, 1], "depth_std_m": std[:, 2],
           "heading_std_deg": np.degrees(std[:, psi_i])}
    if model.name == "ins":
        out.update(vel_north_mps=xs[:, 3], vel_east_mps=xs[:, 4], vel_down_mps=xs[:, 5],
                   roll_deg=np.degrees(xs[:, 6]), pitch_deg=np.degrees(xs[:, 7]),
                   current_north_mps=xs[:, 17], current_east_mps=xs[:, 18],
                   compass_bias_deg=np.degrees(xs[:, 15]), range_scale=xs[:, 16])
    else:
        v = np.stack([model.vel(x) for x in xs])
        out.update(vel_north_mps=v[:, 0], vel_east_mps=v[:, 1], vel_down_mps=v[:, 2],
                   roll_deg=np.degrees(inp.att[:, 0]), pitch_deg=np.degrees(inp.att[:, 1]),
                   current_north_mps=xs[:, 9], current_east_mps=xs[:, 10],
                   compass_bias_deg=np.degrees(xs[:, 7]), range_scale=xs[:, 8])
    return {k: np.asarray(v, float) for k, v in out.items()}
