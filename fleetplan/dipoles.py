"""A multi-dipole model of the ship, fitted to the measured total-field anomaly (beyond the paper).

The ship's field at the survey depths is well described by a line of point dipoles along the
keel (x along the ship, y = 0, at mid-draft). For dipoles at known positions the field is linear
in their moments, so the moments of one pass come from a linear least-squares fit of the
projected anomaly (B_ship . u, u the Earth field's direction in the ship frame on that pass),
refined by Gauss-Newton on the exact total-field anomaly |F u + B_ship| - F. The fit is
regularised (ridge, its weight chosen by generalised cross-validation) because neighbouring
dipoles trade moments. The model then predicts the signature at other depths, and corrects
samples taken a little off their grid point (AUVs are off their lane by tens of centimetres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MU0_4PI_NT = 100.0   # mu0/(4 pi) in nT m^3 / (A m^2)


@dataclass(frozen=True, eq=False)
class DipoleModel:
    positions: np.ndarray   # (K, 3) ship frame, m (x fwd, y stbd, z down)
    moments: np.ndarray     # (K, 3) A m^2, ship frame
    field_dir: np.ndarray   # unit Earth field in the ship frame on this pass
    field_nT: float
    rms_nT: float           # fit residual
    ridge: float

    def field(self, p: np.ndarray) -> np.ndarray:
        """Ship field vector (nT, ship frame) at points (n, 3)."""
        return design(p, self.positions) @ self.moments.ravel()

    def anomaly(self, p: np.ndarray) -> np.ndarray:
        b = self.field(np.asarray(p, float)).reshape(-1, 3)
        return np.linalg.norm(self.field_nT * self.field_dir + b, axis=1) - self.field_nT

    def to_json(self) -> dict:
        return {"positions_m": self.positions.tolist(), "moments_Am2": self.moments.tolist(),
                "rms_nT": self.rms_nT, "ridge": self.ridge}


def design(p: np.ndarray, src: np.ndarray) -> np.ndarray:
    """(3n, 3K) matrix mapping dipole moments to field components at points p."""
    p = np.asarray(p, float)
    n, K = len(p), len(src)
    r = p[:, None, :] - src[None, :, :]                  # (n, K, 3)
    d2 = np.maximum(np.sum(r * r, axis=2), 0.25)
    d = np.sqrt(d2)
    rh = r / d[..., None]
    # B = k (3 (m.rh) rh - m) / d^3  -> block (3x3) = k (3 rh rh' - I) / d^3
    blk = (3.0 * rh[..., :, None] * rh[..., None, :] - np.eye(3)) * (MU0_4PI_NT / d2 / d)[..., None, None]
    return blk.transpose(0, 2, 1, 3).reshape(3 * n, 3 * K)


def keel_line(length_m: float, depth_m: float, centre_x: float = 0.0, count: int | None = None) -> np.ndarray:
    count = count or int(np.clip(round(length_m / 6.0), 4, 16))
    xs = centre_x + np.linspace(-0.45 * length_m, 0.45 * length_m, count)
    return np.column_stack([xs, np.zeros(count), np.full(count, depth_m)])


def fit(points: np.ndarray, anomaly_nT: np.ndarray, field_dir: np.ndarray, field_nT: float,
        positions: np.ndarray, *, gauss_newton: int = 3, max_points: int = 4000) -> DipoleModel:
    """Moments of dipoles at `positions` that reproduce the measured anomaly at `points`."""
    points = np.asarray(points, float)
    a = np.asarray(anomaly_nT, float)
    if len(points) > max_points:
        pick = np.linspace(0, len(points) - 1, max_points).astype(int)
        points, a = points[pick], a[pick]
    u = np.asarray(field_dir, float) / np.linalg.norm(field_dir)
    D = design(points, positions)                            # (3n, 3K)
    n = len(points)
    Dv = D.reshape(n, 3, -1)
    A = np.einsum("j,njk->nk", u, Dv)                        # projected: anomaly ~ u . B
    lam = _gcv_ridge(A, a)
    m = _ridge(A, a, lam)
    for _ in range(gauss_newton):
        b = (D @ m).reshape(n, 3)
        tot = field_nT * u + b
        norm = np.linalg.norm(tot, axis=1)
        pred = norm - field_nT
        J = np.einsum("nj,njk->nk", tot / norm[:, None], Dv)
        dm = _ridge(J, a - pred, lam, prior=m)
        m = m + dm
    b = (D @ m).reshape(n, 3)
    pred = np.linalg.norm(field_nT * u + b, axis=1) - field_nT
    rms = float(np.sqrt(np.mean((pred - a) ** 2)))
    return DipoleModel(np.asarray(positions, float), m.reshape(-1, 3), u, float(field_nT), rms, float(lam))


def _ridge(A, y, lam, prior=None):
    """argmin |A x - y|^2 + lam |x + prior|^2 (prior: the current moments, so lam shrinks the total)."""
    k = A.shape[1]
    rhs = A.T @ y
    if prior is not None:
        rhs = rhs - lam * prior
    return np.linalg.solve(A.T @ A + lam * np.eye(k), rhs)


def _gcv_ridge(A, y):
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    uy = U.T @ y
    resid0 = float(y @ y - uy @ uy)
    best = None
    for lam in s[0] ** 2 * np.logspace(-10, -1, 28):
        f = s ** 2 / (s ** 2 + lam)
        rss = float(np.sum(((1 - f) * uy) ** 2)) + resid0
        dof = len(y) - float(f.sum())
        g = rss / max(dof, 1.0) ** 2
        if best is None or g < best[0]:
            best = (g, lam)
    return best[1]


def earth_dir_ship(field_ned: np.ndarray, heading_deg: float) -> np.ndarray:
    """The Earth field's unit direction in the frame of a level ship on `heading_deg`."""
    h = math.radians(heading_deg)
    R = np.array([[math.cos(h), math.sin(h), 0.0], [-math.sin(h), math.cos(h), 0.0], [0.0, 0.0, 1.0]])
    v = R @ np.asarray(field_ned, float)
    return v / np.linalg.norm(v)
