"""Magnetometer calibration (the paper's section V.A): calibrated = gain . (raw - offset), in nT.

The AUV's own iron distorts what its magnetometer reads: hard iron adds an offset, soft iron
and sensor gains/misalignment a matrix. In a static field the calibrated vector must keep one
magnitude whatever the vehicle's attitude, so the raw samples of a calibration manoeuvre (a
full heading circle at depth) lie on an ellipsoid. The fit:

1. starts: an algebraic ellipsoid fit (a quadric by SVD) when the data excite all three axes,
   else circle/sphere starts; with an attitude record also the linear vector calibration
   (expected body field = G raw - c, ridge toward G = I); the rotation of each start from
   Wahba's problem (SVD);
2. a nonlinear least-squares refinement (scipy `least_squares`) of an upper-triangular gain L,
   the offset, the body-frame rotation Q and the field magnitude's scale: residuals
   |L (raw - offset)| / k - F (F from the run's reference magnetometer, prior 0.05 %, which
   fixes the absolute scale; else IGRF, prior 5 %), the misfit to the Earth field seen in the
   body frame from the attitude record, both under a soft-L1 loss (a piling near the
   manoeuvre is not a calibration), and priors (below); gain = Q L.

A circle at nearly constant roll and pitch keeps the body-vertical field almost constant, so
the vertical axis's gain is barely excited (only its product with the offset is). That is
handled honestly: the gain is regularised toward a sphere (equal gains and no cross-coupling
within `prior_sigma`, each gain near the sensor's nominal 1 within `gain_sigma`), the
magnitude F and the field's inclination fix the vertical offset (up to a sign, which the
attitude record resolves),
and the report gives the conditioning (singular values of the fit's Jacobian) and says which
axes were poorly excited. At the survey's attitude the poorly excited combination contributes a
constant, which the ambient-field subtraction removes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from fleetplan.attitude import body_to_ned


@dataclass(frozen=True, eq=False)
class MagCalibration:
    gain: np.ndarray           # 3x3
    offset: np.ndarray         # 3, nT
    residual_nT: float         # rms of |calibrated| - F over the manoeuvre
    field_nT: float            # F used (mean)
    field_source: str
    swing_nT: float            # peak heading-dependent deviation of |calibrated| (heading_swing)
    raw_swing_nT: float        # the same for the uncalibrated magnitude
    alignment_residual_nT: float  # rms vector misfit after the body-frame rotation
    rotation_deg: float        # angle of that rotation
    condition: float           # smallest / largest singular value of the (scaled) Jacobian
    poorly_excited: tuple      # axis names whose gain follows the prior
    n_samples: int
    t_span: tuple
    notes: tuple = ()
    swing_binned_nT: float = float("nan")  # the same from 10-degree bin means: noise included

    def apply(self, raw) -> np.ndarray:
        return (np.asarray(raw, float) - self.offset) @ self.gain.T

    def to_json(self) -> dict:
        return {"gain": [[float(v) for v in row] for row in self.gain],
                "offset": [float(v) for v in self.offset],
                "residual_nT": float(self.residual_nT), "field_nT": float(self.field_nT),
                "field_source": self.field_source, "swing_nT": float(self.swing_nT),
                "raw_swing_nT": float(self.raw_swing_nT),
                "alignment_residual_nT": float(self.alignment_residual_nT),
                "rotation_deg": float(self.rotation_deg), "condition": float(self.condition),
                "poorly_excited": list(self.poorly_excited), "n_samples": int(self.n_samples),
                "t_span": [float(v) for v in self.t_span], "notes": list(self.notes),
                "swing_binned_nT": float(self.swing_binned_nT)}

    @staticmethod
    def from_json(doc: dict) -> "MagCalibration":
        return MagCalibration(np.array(doc["gain"], float), np.array(doc["offset"], float),
                              float(doc.get("residual_nT", float("nan"))), float(doc.get("field_nT", float("nan"))),
                              str(doc.get("field_source", "")), float(doc.get("swing_nT", float("nan"))),
                              float(doc.get("raw_swing_nT", float("nan"))),
                              float(doc.get("alignment_residual_nT", float("nan"))),
                              float(doc.get("rotation_deg", 0.0)), float(doc.get("condition", float("nan"))),
                              tuple(doc.get("poorly_excited", ())), int(doc.get("n_samples", 0)),
                              tuple(doc.get("t_span", (0.0, 0.0))), tuple(doc.get("notes", ())),
                              float(doc.get("swing_binned_nT", float("nan"))))


def identity(field_nT: float = float("nan"), note: str = "no calibration manoeuvre") -> MagCalibration:
    return MagCalibration(np.eye(3), np.zeros(3), float("nan"), field_nT, "", float("nan"), float("nan"),
                          float("nan"), 0.0, float("nan"), (), 0, (0.0, 0.0), (note,))


# ----------------------------------------------------------------------------- the manoeuvre

def find_circle(t: np.ndarray, heading_deg: np.ndarray, depth_t: np.ndarray | None = None,
                depth_m: np.ndarray | None = None, *, max_window_s: float = 600.0,
                depth_tolerance_m: float = 1.0, min_depth_m: float = 0.5,
                candidates: list[tuple[float, float]] | None = None) -> tuple[float, float] | None:
    """The first time span where the heading sweeps >= 360 deg one way at a steady depth.

    `candidates` (e.g. the plan's `calibrate` legs) restrict the search to those spans.
    """
    t = np.asarray(t, float)
    if t.size < 10:
        return None
    psi = np.unwrap(np.radians(np.asarray(heading_deg, float)))
    step = max(1, int(round(1.0 / max(np.median(np.diff(t)), 1e-3))))  # try a start each second
    spans = candidates or [(t[0], t[-1])]
    for a, b in spans:
        idx = np.flatnonzero((t >= a) & (t <= b))
        if idx.size < 10:
            continue
        # the tightest full circle: a straight run before it is not part of the manoeuvre (and
        # may pass a piling or the ship)
        best = None
        for i in idx[::step]:
            hi = np.searchsorted(t, t[i] + max_window_s)
            hi = min(hi, idx[-1] + 1)
            seg = np.abs(psi[i:hi] - psi[i])
            done = np.flatnonzero(seg >= 2 * math.pi)
            if not done.size:
                continue
            j = i + int(done[0])
            if depth_m is not None and depth_t is not None and len(depth_t):
                sel = (depth_t >= t[i]) & (depth_t <= t[j])
                if sel.any():
                    d = depth_m[sel]
                    if np.median(d) < min_depth_m or np.ptp(d) > 2 * depth_tolerance_m:
                        continue
            # one way: the sweep must be (nearly) monotonic, judged on ~2 s steps so that a
            # compass's sample-to-sample noise or a yaw wobble does not read as turning back
            dpsi = np.diff(psi[i:j + 1:2 * step])
            if dpsi.size < 3 or abs(dpsi.sum()) < 0.9 * np.abs(dpsi).sum():
                continue
            if best is None or t[j] - t[i] < best[1] - best[0] - 1e-9:
                best = (t[i], t[j], i, j, hi)
            elif t[i] > best[1]:
                break  # past the first circle found
        if best is None:
            continue
        _, _, i, j, hi = best
        # extend while it keeps turning the same way (a second circle helps the fit)
        sign = np.sign(psi[j] - psi[i])
        k = j
        # and back to where the turn began, forward while it goes on (at most two circles):
        # a step of ~2 s belongs to the turn while it turns the same way at a third of the rate
        rate = abs(psi[j] - psi[i]) / max(t[j] - t[i], 1e-9)
        w = max(1, 2 * step)
        lo = idx[0]
        while i - w >= lo and (psi[i] - psi[i - w]) * sign > rate * (t[i] - t[i - w]) / 3 \
                and abs(psi[k] - psi[i - w]) < 4 * math.pi:
            i -= w
        while k + w < hi and (psi[k + w] - psi[k]) * sign > rate * (t[k + w] - t[k]) / 3 \
                and abs(psi[k + w] - psi[i]) < 4 * math.pi:
            k += w
        return float(t[i]), float(t[k])
    return None


# ----------------------------------------------------------------------------- the fit

def ellipsoid_fit(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Algebraic ellipsoid: returns (offset, shape matrix A with (x-o)'A(x-o) = 1, conditioning)."""
    x = np.asarray(x, float)
    c = x.mean(0)
    s = np.abs(x - c).max() or 1.0
    y = (x - c) / s
    D = np.column_stack([y[:, 0] ** 2, y[:, 1] ** 2, y[:, 2] ** 2, 2 * y[:, 0] * y[:, 1], 2 * y[:, 0] * y[:, 2],
                         2 * y[:, 1] * y[:, 2], 2 * y[:, 0], 2 * y[:, 1], 2 * y[:, 2], np.ones(len(y))])
    _, sv, vt = np.linalg.svd(D, full_matrices=False)
    cond = float(sv[-2] / sv[0])  # a second near-zero singular value: the quadric is not unique
    v = vt[-1]
    A = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
    b = v[6:9]
    if np.linalg.det(A) == 0:
        return None
    o = -np.linalg.solve(A, b)
    k = o @ A @ o - v[9]
    A = A / k
    if np.any(np.linalg.eigvalsh(A) <= 0) or cond < 1e-4:
        return None
    return c + s * o, A / (s * s), cond


def _tri(p):
    return np.array([[p[0], p[1], p[2]], [0.0, p[3], p[4]], [0.0, 0.0, p[5]]])


def wahba(calibrated: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """Rotation Q minimising sum |expected - Q calibrated|^2 (SVD solution of Wahba's problem)."""
    B = expected.T @ calibrated
    U, _, Vt = np.linalg.svd(B)
    d = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return U @ np.diag([1.0, 1.0, d]) @ Vt


def body_field(field_ned: np.ndarray, roll_deg, pitch_deg, heading_deg) -> np.ndarray:
    """The Earth field (NED, per sample (n,3) or one vector) seen in the body frame."""
    R = body_to_ned(*(np.radians(np.asarray(a, float)) for a in (roll_deg, pitch_deg, heading_deg)))
    f = np.broadcast_to(np.asarray(field_ned, float), R.shape[:-1])
    return np.einsum("nji,nj->ni", R, f)


def _rotvec_matrix(r):
    th = float(np.linalg.norm(r))
    if th < 1e-12:
        return np.eye(3)
    k = r / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def _soft(r: np.ndarray, scale: float = 3.0) -> np.ndarray:
    """Residuals transformed so their squares follow the soft-L1 loss beyond `scale` sigmas:
    a local anomaly (a piling, a boat) near the manoeuvre pulls the fit little. Applied to the
    data terms only, so the priors keep their full weight."""
    z = r / scale
    return scale * np.sign(z) * np.sqrt(2.0 * (np.sqrt(1.0 + z * z) - 1.0))


def _rotvec(Q: np.ndarray) -> np.ndarray:
    ang = math.acos(max(-1.0, min(1.0, (np.trace(Q) - 1) / 2)))
    if ang < 1e-9 or math.sin(ang) < 1e-9:
        return np.zeros(3)
    w = np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])
    return w / (2 * math.sin(ang)) * ang


def _vector_start(raw: np.ndarray, expected: np.ndarray, ridge: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Linear least squares for expected = G raw - c, each row of G pulled toward the identity."""
    m = raw.mean(0)
    A = np.column_stack([raw - m, np.ones(len(raw))])
    lam = ridge * float(np.sum((raw - m) ** 2)) / len(raw) * len(raw)
    reg = np.diag([lam, lam, lam, 0.0])
    G = np.empty((3, 3))
    c = np.empty(3)
    for i in range(3):
        prior = np.zeros(4)
        prior[i] = lam
        sol = np.linalg.solve(A.T @ A + reg, A.T @ expected[:, i] + prior)
        G[i] = sol[:3]
        c[i] = sol[3] - sol[:3] @ m           # expected = G (raw - m) + b = G raw - (G m - b)
        c[i] = -c[i]
    # expected = G raw + c  ->  G (raw - o) with o = -G^-1 c
    o = -np.linalg.solve(G, c)
    return G, o


def fit(raw: np.ndarray, field_nT, *, attitude: tuple | None = None, field_dir_ned: np.ndarray | None = None,
        t: np.ndarray | None = None, field_source: str = "", noise_nT: float = 10.0,
        prior_sigma: float = 0.03, attitude_sigma_deg: float = 1.0, field_sigma_frac: float = 0.05, gain_sigma: float = 0.02,
        max_samples: int = 600) -> MagCalibration:
    """Calibrate from raw samples of a manoeuvre (n,3). `field_nT`: scalar or per sample.

    `attitude` = (roll_deg, pitch_deg, heading_deg) per sample (true heading) and
    `field_dir_ned` the Earth field's direction enable the body-frame alignment; they also
    fix what a level circle cannot: how the magnitude splits between horizontal and vertical
    (the inclination), weighted by the attitude record's accuracy `attitude_sigma_deg`.
    """
    raw = np.asarray(raw, float)
    n = raw.shape[0]
    if n < 20:
        raise ValueError("too few samples for a calibration")
    pick = np.linspace(0, n - 1, min(n, max_samples)).astype(int)
    x = raw[pick]
    Fall = np.broadcast_to(np.asarray(field_nT, float), (n,)).copy()
    F = Fall[pick]
    Fm = float(np.mean(F))
    notes = []
    use_att = attitude is not None and field_dir_ned is not None
    if use_att:
        roll, pitch, heading = (np.asarray(a, float) for a in attitude)
        u = np.asarray(field_dir_ned, float) / np.linalg.norm(field_dir_ned)
        exp_all = body_field(u, roll, pitch, heading) * Fall[:, None]
        exp = exp_all[pick]
    # 1. a start: the algebraic ellipsoid when all three axes are excited (a flat cloud, such as
    # a level circle, lies on a whole family of quadrics and the algebraic fit returns any one)
    spread = np.linalg.svd(x - x.mean(0), compute_uv=False)
    flat = spread[2] < 0.25 * spread[0]
    el = None if flat else ellipsoid_fit(x)
    starts = []
    if el is not None:
        o0, A, _ = el
        R0 = np.linalg.cholesky(A * Fm * Fm).T  # R0'R0 = A F^2: |R0 (x - o0)| = F
        starts.append((R0, o0))
    else:
        notes.append("manoeuvre data are flat (a level circle): gain regularised toward a sphere")
        c = x.mean(0)
        _, _, Vt = np.linalg.svd(x - c, full_matrices=False)
        normal = Vt[2]
        rho = float(np.mean(np.linalg.norm((x - c) @ Vt[:2].T, axis=1)))
        hz = math.sqrt(max(Fm * Fm - rho * rho, 0.0))
        starts += [(np.eye(3), c + hz * normal), (np.eye(3), c - hz * normal)]
    # the rotation's start from Wahba's problem on each start
    sig_v = Fm * math.radians(attitude_sigma_deg)
    iu = np.triu_indices(3)

    def unpack(p):
        return _tri(p[:6]), p[6:9], _rotvec_matrix(p[9:12])

    # the field magnitude is known to `field_sigma_frac` (a reference magnetometer: well; IGRF:
    # the site differs by hundreds of nT), so it is a parameter with that prior: a forced wrong
    # magnitude would drive the gain toward a distorted, far-off ellipsoid
    def resid(p):
        L, o, Q = unpack(p)
        k = math.exp(p[12])
        c = (x - o) @ L.T
        # divided by the scale: shrinking gains and magnitude together must not pay
        r = [_soft((np.linalg.norm(c, axis=1) / k - F) / noise_nT)]
        diag = p[[0, 3, 5]]
        r.append((diag - diag.mean()) / prior_sigma)      # sphere prior: equal gains ...
        r.append(p[[1, 2, 4]] / prior_sigma)              # ... no cross-coupling
        r.append((diag - 1.0) / gain_sigma)                # and the sensor's nominal gain
        r.append(np.array([p[12] / field_sigma_frac]))
        if use_att:
            # relative to the magnitude, so shrinking everything is not a way to fit better
            r.append(_soft(((exp - c @ Q.T / k) / sig_v).ravel()) / math.sqrt(3.0))
        return np.concatenate(r)

    tried = []
    for L0, o0 in starts:
        c0 = (x - o0) @ L0.T
        rv0 = _rotvec(wahba(c0, exp)) if use_att else np.zeros(3)
        p0 = np.concatenate([L0[iu], o0, rv0, [0.0]])
        tried.append((float(np.sum(resid(p0) ** 2)), p0))
    if use_att:
        # the linear vector calibration (expected body field = G raw - c, ridge toward G = I for
        # what the manoeuvre does not excite) is a start close to the answer whatever the data
        G, o_lin = _vector_start(x, exp)
        Qs, Rs = np.linalg.qr(G)
        S = np.diag(np.sign(np.diag(Rs)))
        Qs, Rs = Qs @ S, S @ Rs
        if np.linalg.det(Qs) > 0:
            p0 = np.concatenate([Rs[iu], o_lin, _rotvec(Qs), [0.0]])
            tried.append((float(np.sum(resid(p0) ** 2)), p0))
    # mirror starts (a flat circle's offset +- along its normal): the attitude record tells them
    # apart at once, so refine only the better one
    p0 = min(tried, key=lambda c: c[0])[1]
    # a robust loss: a piling or a boat near the manoeuvre is a local anomaly, not a calibration
    sol = optimize.least_squares(resid, p0, method="trf", x_scale="jac", max_nfev=1000)
    L, o, Q = unpack(sol.x)
    if not use_att:
        Q = np.eye(3)
        notes.append("no attitude record: gain is not aligned with the body axes")
    gain = Q @ L
    k_field = math.exp(sol.x[12])
    Fall = Fall * k_field
    Fm = Fm * k_field
    if use_att:
        exp_all = exp_all * k_field
    if abs(k_field - 1) > 2 * field_sigma_frac:
        notes.append(f"field magnitude fitted {100 * (k_field - 1):+.2f} % from the given {field_source or 'value'}")
    cal_all = (raw - o) @ gain.T
    mag = np.linalg.norm(cal_all, axis=1)
    dev = mag - Fall
    residual = float(np.sqrt(np.mean(dev ** 2)))
    rawm = np.linalg.norm(raw, axis=1)
    if use_att:
        # heading-dependent swing: the deviation curve in heading, so sensor noise is not
        # mistaken for a heading effect (the paper's -475 nT was systematic)
        swing = heading_swing(heading, dev)
        raw_swing = heading_swing(heading, rawm)
        swing_binned = heading_swing_binned(heading, dev)
    else:
        swing = float(np.max(np.abs(dev - dev.mean())))
        raw_swing = float(np.max(np.abs(rawm - rawm.mean())))
        swing_binned = float("nan")
    vec_res = float(np.sqrt(np.mean(np.sum((exp_all - cal_all) ** 2, axis=1)))) if use_att else float("nan")
    # conditioning of the scalar (static-field) part alone: what the manoeuvre determines
    J = sol.jac[: x.shape[0], :9]
    colscale = np.linalg.norm(J, axis=0)
    colscale[colscale == 0] = 1.0
    svals = np.linalg.svd(J / colscale, compute_uv=False)
    cond = float(svals[-1] / svals[0])
    # body axes the manoeuvre barely rotates: the field along them hardly changes, so only the
    # product of their gain with the offset is determined; the gain follows the prior
    weak = [name for name, s_ in zip(("x", "y", "z"), np.ptp(cal_all, axis=0)) if s_ < 0.2 * Fm]
    if weak:
        notes.append(f"axis {','.join(weak)} poorly excited by the manoeuvre: its gain follows the sphere prior")
    angle = float(np.degrees(np.arccos(np.clip((np.trace(Q) - 1) / 2, -1, 1))))
    span = (float(t[0]), float(t[-1])) if t is not None and len(t) else (0.0, 0.0)
    return MagCalibration(gain, o, residual, Fm, field_source, swing, raw_swing, vec_res, angle, cond,
                          tuple(weak), n, span, tuple(notes), swing_binned)


def heading_swing(heading_deg, value, order: int = 4, bin_deg: float = 10.0) -> float:
    """Peak |heading-dependent part| of `value`: the deviation curve over the headings flown.

    The curve is a least-squares Fourier series in heading up to `order` (the classical compass
    deviation coefficients: hard iron gives the first harmonic, soft iron the second; 3 and 4 are
    margin for what those leave at second order), peak |curve - its constant| on a 1-degree
    grid. Bin means would not do: the fluxgate's slow noise (tens of nT correlated over about
    a second) is barely averaged in a 10-degree bin of a circle flown in a minute, so the peak
    bin mean is set by noise (about 20 nT with no heading effect at all), not by the calibration.
    Headings not flown (fewer than 3 samples in a `bin_deg` bin) are not evaluated; with too few
    bins for the series, its order is lowered.
    """
    h = np.mod(np.asarray(heading_deg, float), 360.0)
    v = np.asarray(value, float)
    ok = np.isfinite(h) & np.isfinite(v)
    h, v = h[ok], v[ok]
    b = (h // bin_deg).astype(int)
    ks, counts = np.unique(b, return_counts=True)
    flown = ks[counts >= 3]
    if not flown.size:
        return float("nan")
    order = int(min(order, (flown.size - 1) // 2))
    if order < 1:
        return float("nan")
    r = np.radians(h)
    A = np.column_stack([np.ones_like(r)] + [f(k * r) for k in range(1, order + 1) for f in (np.cos, np.sin)])
    coef, *_ = np.linalg.lstsq(A, v, rcond=None)
    g = np.arange(0.0, 360.0, 1.0)
    g = g[np.isin((g // bin_deg).astype(int), flown)]
    gr = np.radians(g)
    G = np.column_stack([f(k * gr) for k in range(1, order + 1) for f in (np.cos, np.sin)])
    return float(np.max(np.abs(G @ coef[1:])))


def heading_swing_binned(heading_deg, value, bin_deg: float = 10.0) -> float:
    """Peak |mean in a heading bin - mean of the bin means|: the heading effect plus the noise
    left in a bin's mean (kept in the report beside `heading_swing` to show that floor)."""
    h = np.mod(np.asarray(heading_deg, float), 360.0)
    v = np.asarray(value, float)
    b = (h // bin_deg).astype(int)
    means = [v[b == k].mean() for k in np.unique(b) if (b == k).sum() >= 3]
    if not means:
        return float("nan")
    means = np.array(means)
    return float(np.max(np.abs(means - means.mean())))


def compare(cals: dict[str, MagCalibration]) -> list[dict]:
    """One row per vehicle, for the printed table and the report."""
    rows = []
    for name, c in sorted(cals.items()):
        sv = np.linalg.svd(c.gain, compute_uv=False)
        rows.append({"vehicle": name, "residual_nT": c.residual_nT, "swing_nT": c.swing_nT,
                     "swing_binned_nT": c.swing_binned_nT, "raw_swing_nT": c.raw_swing_nT, "offset_nT": float(np.linalg.norm(c.offset)),
                     "gain_min": float(sv.min()), "gain_max": float(sv.max()),
                     "alignment_residual_nT": c.alignment_residual_nT, "rotation_deg": c.rotation_deg,
                     "condition": c.condition, "poorly_excited": list(c.poorly_excited), "n_samples": c.n_samples})
    return rows


# ----------------------------------------------------------------------------- a vehicle's log

def calibrate_log(log, *, reference: tuple[np.ndarray, np.ndarray] | None = None,
                  nav: dict | None = None, spans: list[tuple[float, float]] | None = None,
                  noise_nT: float = 10.0) -> MagCalibration:
    """Find the manoeuvre in a VehicleLog and calibrate its magnetometer.

    `reference` = (t, b_total_nT) from the run's reference magnetometer; `nav` = smoothed
    navigation columns (true heading, roll, pitch) or else the compass + declination and
    attitude streams are used; `spans` = the plan's calibrate legs to search first.
    """
    from fleetplan import geomag, lowpass
    from fleetplan.nav.post import declination_for

    if not log.has("mag"):
        raise ValueError("no magnetometer stream")
    m = log.streams["mag"]
    t = m["t"]
    raw = np.column_stack([m["bx_nT"], m["by_nT"], m["bz_nT"]])
    bad = lowpass.saturated(raw)
    if nav is not None:
        ht, hd = nav["t"], nav["heading_deg"]
    elif log.has("compass"):
        ht = log.streams["compass"]["t"]
        hd = log.streams["compass"]["heading_deg"] + declination_for(log)[0]
    else:
        ht, hd = t, np.degrees(np.arctan2(-raw[:, 1], raw[:, 0]))  # a crude magnetic heading
    dt_, dd = (log.streams["depth"]["t"], log.streams["depth"]["depth_m"]) if log.has("depth") else (None, None)
    span = None
    if spans:
        # vehicles are early or late: look a minute either side of the planned legs
        span = find_circle(ht, hd, dt_, dd, candidates=[(a - 60.0, b + 60.0) for a, b in spans])
    outside = False
    if span is None:
        span = find_circle(ht, hd, dt_, dd)
        outside = bool(spans) and span is not None
    if span is None:
        raise ValueError("no full heading circle at steady depth found")
    sel = (t >= span[0]) & (t <= span[1]) & ~bad
    if sel.sum() < 20:
        raise ValueError("too few good magnetometer samples in the manoeuvre")
    filt = lowpass.lowpass(t, raw, exclude=bad)
    ts, xs = t[sel], filt[sel]
    igrf = geomag.earth_field_ned(log.origin.lat, log.origin.lon, log.epoch)
    if reference is not None and len(reference[0]):
        F = np.interp(ts, reference[0], reference[1])
        source = "reference magnetometer"
    else:
        F = float(np.linalg.norm(igrf))
        source = "IGRF (no reference magnetometer: absolute scale from the model)"
    unwrap = np.degrees(np.unwrap(np.radians(hd)))
    heading_s = np.interp(ts, ht, unwrap)
    if nav is not None and "roll_deg" in nav:
        roll = np.interp(ts, nav["t"], nav["roll_deg"])
        pitch = np.interp(ts, nav["t"], nav["pitch_deg"])
    elif log.has("attitude"):
        a = log.streams["attitude"]
        roll = np.interp(ts, a["t"], a["roll_deg"])
        pitch = np.interp(ts, a["t"], a["pitch_deg"])
    else:
        roll = pitch = np.zeros(ts.size)
    cal = fit(xs, F, attitude=(roll, pitch, heading_s), field_dir_ned=igrf, t=ts, field_source=source,
              noise_nT=noise_nT, field_sigma_frac=0.0005 if reference is not None and len(reference[0]) else 0.05)
    if outside:
        from dataclasses import replace
        cal = replace(cal, notes=cal.notes + ("no full circle in the plan's calibrate legs: used a turn at "
                                              f"{span[0]:.0f}-{span[1]:.0f} s instead (check it was clear of the ship)",))
    return cal
