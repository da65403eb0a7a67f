"""Magnetic field of the world and the fluxgate that measures it.

Sources, all in local NED (nT): the Earth's main field at the site and date (IGRF-14 through
`fleetplan.geomag`) plus a site offset (real sites differ from the model by hundreds of nT) and
a slow drift; the ship as a line of dipoles along the keel at mid-draft, each with a permanent
moment fixed in the ship frame and an induced moment that follows the Earth field *in the ship
frame* (so the signature changes with heading); steel pilings as vertical pipes magnetised by
induction. On the vehicle: its own hard and soft iron and motor field, then the sensor's axis
misalignment and scale errors, noise, 16-bit quantisation and saturation.

The fluxgate samples at 12.5 kHz and the DAQ averages down to the log rate. Simulating every
ADC sample at 1000x real time is out of reach, so each logged sample is drawn from the
distribution of the boxcar mean of the raw samples it stands for: white noise shrinks by
sqrt(n), dithered quantisation error shrinks likewise, a sinusoid (motor ripple) is attenuated
by the boxcar's sinc response, and saturation clips before averaging.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetplan.attitude import body_to_ned, body_to_ned_trig
from fleetplan.errors import UserError

MU0_4PI_NT = 100.0   # mu0/(4 pi) in nT * m^3 / (A m^2)
BUFFERED_PAIRS = 2000  # from this many point-dipole pairs on, `_dipole_sum` works in buffers


def dipole_field_nt(points: np.ndarray, sources: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """Field (nT) at points (M,3) of K dipoles at sources (K,3) or (M,K,3), moments likewise (A m^2)."""
    src = np.broadcast_to(sources, (len(points),) + np.shape(sources)[-2:])
    mom = np.broadcast_to(moments, src.shape)
    rx = points[:, 0, None] - src[..., 0]
    ry = points[:, 1, None] - src[..., 1]
    rz = points[:, 2, None] - src[..., 2]
    return _dipole_sum(rx, ry, rz, mom[..., 0], mom[..., 1], mom[..., 2])


def _dipole_sum(rx, ry, rz, mx, my, mz) -> np.ndarray:
    """Sum over axis 1 of the dipole fields (nT) for offsets r and moments m, each (M, K).

    Worked in four buffers (out=) rather than a fresh (M, K) array per operation: a 50 Hz
    block has ~10^5 point-dipole pairs, and each new temporary costs its page faults. The
    operations and their order are those of the formula written out:
        r2 = max(rx*rx + ry*ry + rz*rz, 0.01); k = 3 (mx*rx + my*ry + mz*rz) / r2
        b = sum over the dipoles of (k r - m) / r2^1.5, where 1 / r2^1.5 = (1/r2) sqrt(1/r2)
    """
    shape = np.broadcast(rx, ry, rz, mx, my, mz).shape
    add = np.add.reduce      # .sum(axis=1) without its Python wrapper; columns filled in place of column_stack
    b = np.empty((shape[0], 3))
    if shape[0] * shape[-1] < BUFFERED_PAIRS:
        # a compass sample's few points: fewer numpy calls beat fewer temporaries
        r2 = np.maximum(rx * rx + ry * ry + rz * rz, 0.01)
        inv_r2 = 1.0 / r2
        inv_r3 = inv_r2 * np.sqrt(inv_r2)
        k = 3.0 * (mx * rx + my * ry + mz * rz) * inv_r2
        b[:, 0] = add((k * rx - mx) * inv_r3, axis=1)
        b[:, 1] = add((k * ry - my) * inv_r3, axis=1)
        b[:, 2] = add((k * rz - mz) * inv_r3, axis=1)
        return MU0_4PI_NT * b
    inv_r2, inv_r3, k, tmp = (np.empty(shape) for _ in range(4))
    mul = np.multiply
    r2 = mul(rx, rx, out=inv_r2)
    r2 += mul(ry, ry, out=tmp)
    r2 += mul(rz, rz, out=tmp)
    np.maximum(r2, 0.01, out=r2)             # a sensor never sits inside a dipole
    np.divide(1.0, r2, out=inv_r2)
    mul(inv_r2, np.sqrt(inv_r2, out=inv_r3), out=inv_r3)
    mul(mx, rx, out=k)
    k += mul(my, ry, out=tmp)
    k += mul(mz, rz, out=tmp)
    mul(3.0, k, out=k)
    k *= inv_r2
    for c, (r, m) in enumerate(((rx, mx), (ry, my), (rz, mz))):
        mul(k, r, out=tmp)
        tmp -= m
        tmp *= inv_r3
        b[:, c] = add(tmp, axis=1)
    return MU0_4PI_NT * b


def rot_z(heading_rad: np.ndarray) -> np.ndarray:
    """(M,3,3) rotations body/ship -> NED for a level frame at the given heading."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def rot_body_to_ned(roll, pitch, yaw) -> np.ndarray:
    """(M,3,3) ZYX Euler rotation body -> NED (eq. 26's R_a)."""
    return body_to_ned(roll, pitch, yaw)


def rot_body_to_ned_trig(roll, pitch, yaw) -> tuple[np.ndarray, tuple]:
    """`rot_body_to_ned` with the (sin, cos) of roll and pitch it computed: the IMU needs them
    again for its body rates (`vehicle.body_rates_trig`)."""
    return body_to_ned_trig(roll, pitch, yaw)


def ned_to_body(roll, pitch, yaw, v: np.ndarray) -> np.ndarray:
    """(M,3) body-frame components of NED vectors v (M,3): R^T v for eq. 26's R, without
    building the matrices (yaw, then pitch, then roll undone in turn)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    x1 = cy * v[:, 0] + sy * v[:, 1]
    y1 = cy * v[:, 1] - sy * v[:, 0]
    x2 = cp * x1 - sp * v[:, 2]
    z2 = sp * x1 + cp * v[:, 2]
    out = np.empty_like(v)
    out[:, 0] = x2
    out[:, 1] = cr * y1 + sr * z2
    out[:, 2] = cr * z2 - sr * y1
    return out


@dataclass(frozen=True, eq=False)
class EarthField:
    """Main field + site offset + slow drift (nT, NED), uniform over the survey area."""

    main_ned: np.ndarray       # IGRF at the site and date
    offset_ned: np.ndarray     # site anomaly: real sites differ from the model
    drift_amplitude_nt: float
    drift_period_s: float
    drift_rate_nt_per_h: float
    drift_phase: float

    def __post_init__(self) -> None:
        ambient = self.main_ned + self.offset_ned      # constant: summed once, not per sample block
        object.__setattr__(self, "_ambient", (ambient[None, :], np.linalg.norm(ambient)))

    def at(self, t: np.ndarray) -> np.ndarray:
        """(M,3) field at times t; the drift scales the whole vector (the total field moves)."""
        t = np.asarray(t, float)
        ambient, total = self._ambient
        d = (self.drift_amplitude_nt * np.sin(2 * np.pi * t / self.drift_period_s + self.drift_phase)
             + self.drift_rate_nt_per_h * t / 3600.0)
        return ambient * (1.0 + d / total)[:, None]

    def total_nt(self, t) -> np.ndarray:
        return np.linalg.norm(self.at(np.atleast_1d(t)), axis=1)


@dataclass(frozen=True, eq=False)
class ShipMagnet:
    """Multi-dipole ship: positions in the ship frame (x bow, y stbd, z down from the waterline)."""

    positions: np.ndarray      # (K,3) m
    permanent: np.ndarray      # (K,3) A m^2, ship frame
    induced: np.ndarray        # (K,3) A m^2 per uT of Earth field along each ship axis

    @classmethod
    def from_model(cls, model: dict, length_m: float | None = None) -> "ShipMagnet":
        d = model["dipoles"]
        x = np.asarray(d["x_m"], float)
        scale = 1.0 if not length_m else float(length_m) / float(model["ship"]["length_m"])
        pos = np.column_stack([x * scale, np.zeros_like(x), np.full_like(x, float(d["z_m"]))])
        return cls(pos, np.asarray(d["permanent_am2"], float), np.asarray(d["induced_am2_per_ut"], float))

    def field_nt(self, points: np.ndarray, ship_ne: np.ndarray, heading_rad: np.ndarray,
                 earth_ned: np.ndarray) -> np.ndarray:
        """Field at points (M,3) for ship position (M,2), heading (M,) and Earth field (M,3).

        Worked in the ship frame, where the dipoles sit still: the Earth field is rotated in to
        set the induced moments, the field is summed there and rotated back to NED.
        """
        c, s = np.cos(heading_rad), np.sin(heading_rad)
        dn, de = points[:, 0] - ship_ne[:, 0], points[:, 1] - ship_ne[:, 1]
        px, py = c * dn + s * de, -s * dn + c * de
        ex = (c * earth_ned[:, 0] + s * earth_ned[:, 1]) / 1000.0      # uT along the ship's axes
        ey = (-s * earth_ned[:, 0] + c * earth_ned[:, 1]) / 1000.0
        ez = earth_ned[:, 2] / 1000.0
        P, I, X = self.permanent, self.induced, self.positions
        mx = P[:, 0] + I[:, 0] * ex[:, None]
        my = P[:, 1] + I[:, 1] * ey[:, None]
        mz = P[:, 2] + I[:, 2] * ez[:, None]
        b = _dipole_sum(px[:, None] - X[:, 0], py[:, None] - X[:, 1], points[:, 2, None] - X[:, 2], mx, my, mz)
        out = np.empty_like(b)
        out[:, 0], out[:, 1], out[:, 2] = c * b[:, 0] - s * b[:, 1], s * b[:, 0] + c * b[:, 1], b[:, 2]
        return out


@dataclass(frozen=True, eq=False)
class Piling:
    """A vertical steel pipe magnetised by the Earth field: a line of induced dipoles.

    The axial (vertical) magnetisation of a long pipe concentrates its field at the ends, so
    the top end near the surface is what a shallow vehicle passing close by feels; the
    transverse part gives a 1/rho^2 line-dipole field along the whole length.
    """

    north_m: float
    east_m: float
    top_m: float               # depth of the top (negative: above the water)
    bottom_m: float
    steel_area_m2: float
    chi_axial: float           # effective susceptibilities (demagnetisation included)
    chi_transverse: float
    segments: int = 48

    def field_nt(self, points: np.ndarray, earth_ned: np.ndarray) -> np.ndarray:
        z = np.linspace(self.top_m, self.bottom_m, self.segments + 1)
        zc = 0.5 * (z[1:] + z[:-1])
        dl = (self.bottom_m - self.top_m) / self.segments
        src = np.column_stack([np.full_like(zc, self.north_m), np.full_like(zc, self.east_m), zc])
        h = earth_ned * 1e-9 / (4e-7 * np.pi)                # A/m
        m = self.steel_area_m2 * dl * np.column_stack(
            [self.chi_transverse * h[:, 0], self.chi_transverse * h[:, 1], self.chi_axial * h[:, 2]])
        # only points within reach get the sum; others are far enough to ignore (< 0.1 nT)
        out = np.zeros_like(points)
        near = np.hypot(points[:, 0] - self.north_m, points[:, 1] - self.east_m) < 150.0
        if near.any():
            out[near] = dipole_field_nt(points[near], src, m[near][:, None, :])
        return out


# A 1.2 m steel pipe pile standing 2 m out of 15 m of water. The effective axial susceptibility
# (demagnetisation and remanence from driving lumped in) is set so that a pass at 1.5 m and 1 m
# depth sees ~8,000 nT and a +-10 deg compass swing, as the paper's piling did (sec. V-B).
PILING_DEFAULTS = {"diameter_m": 1.2, "wall_m": 0.025, "top_m": -2.0, "bottom_m": 15.0,
                   "chi_axial": 350.0, "chi_transverse": 2.0, "segments": 48}


def pilings_from_config(items: list[dict]) -> tuple[Piling, ...]:
    out = []
    for p in items:
        unknown = set(p) - set(PILING_DEFAULTS) - {"north_m", "east_m"}
        if unknown:
            raise UserError("unknown key", key=f"pilings.{sorted(unknown)[0]}")
        q = {**PILING_DEFAULTS, **p}
        d, wall = float(q["diameter_m"]), float(q["wall_m"])
        area = np.pi * (d * wall - wall * wall) if wall < d / 2 else np.pi * d * d / 4
        out.append(Piling(float(q["north_m"]), float(q["east_m"]), float(q["top_m"]), float(q["bottom_m"]),
                          area, float(q["chi_axial"]), float(q["chi_transverse"]), int(q["segments"])))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class VehicleMagnet:
    """One AUV's own field and its fluxgate's errors: B_s = A (C B_body + h + motor) + noise."""

    hard_iron: np.ndarray      # (3,) nT, body
    soft_iron: np.ndarray      # (3,3)
    sensor: np.ndarray         # (3,3) misalignment and scale errors of the fluxgate axes
    motor_per_rpm: np.ndarray  # (3,) nT per rpm (motor current field)
    ripple_nt: float           # motor ripple amplitude at the propeller frequency

    @classmethod
    def draw(cls, params: dict, rng: np.random.Generator) -> "VehicleMagnet":
        h = np.asarray(params["hard_iron_nt"], float) + rng.normal(0, params["hard_iron_spread_nt"], 3)
        c = np.asarray(params["soft_iron"], float) + rng.normal(0, params["soft_iron_spread"], (3, 3))
        ang = np.radians(params["misalignment_max_deg"]) * rng.uniform(-1, 1, 3)
        # small rotations mixing each axis into the others: non-orthogonal axes under 1 degree
        mis = np.eye(3) + np.array([[0, ang[0], -ang[1]], [-ang[0] * 0.5, 0, ang[2]], [ang[1] * 0.5, -ang[2] * 0.5, 0]])
        scale = 1.0 + params["scale_error_max"] * rng.uniform(-1, 1, 3)
        return cls(h, c, scale[:, None] * mis, np.asarray(params["motor_nt_per_krpm"], float) / 1000.0,
                   float(params["motor_ripple_nt"]))

    def apply(self, b_body: np.ndarray, rpm: np.ndarray) -> np.ndarray:
        """Noise-free sensor output (M,3) for body-frame field (M,3) and propeller rpm (M,)."""
        b = b_body @ self.soft_iron.T + self.hard_iron + rpm[:, None] * self.motor_per_rpm
        return b @ self.sensor.T


def fluxgate_decimate(b_sensor: np.ndarray, rng: np.random.Generator, *, n_avg: int, noise_nt: float,
                      lsb_nt: float, range_nt: float) -> np.ndarray:
    """The logged boxcar mean of `n_avg` raw ADC samples, drawn in distribution (see module doc)."""
    clipped = np.clip(b_sensor, -range_nt, range_nt)
    sigma_raw = np.hypot(noise_nt, lsb_nt / np.sqrt(12.0))
    if noise_nt >= 0.5 * lsb_nt:
        # noise dithers the quantiser: the mean's error is Gaussian, sigma_raw / sqrt(n)
        mean = clipped + rng.normal(0.0, sigma_raw / np.sqrt(n_avg), clipped.shape)
        step = lsb_nt / n_avg
    else:
        # too little noise to dither: every raw sample rounds the same way
        mean = clipped + rng.normal(0.0, noise_nt / np.sqrt(n_avg), clipped.shape)
        step = lsb_nt
    return np.clip(np.round(mean / step) * step, -range_nt, range_nt)


def paper_lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float = 5.0, order: int = 5,
                  stop_db: float = 40.0) -> np.ndarray:
    """The paper's non-causal 5 Hz, 5th-order Chebyshev II lowpass (sec. V-A).

    The paper quotes "a cutoff attenuation of 1 dB"; a Chebyshev II with a 1 dB stopband barely
    filters, so the stopband attenuation is a parameter (40 dB by default) with the stopband
    edge at the cutoff.
    """
    from scipy.signal import cheby2, sosfiltfilt

    sos = cheby2(order, stop_db, cutoff_hz, btype="low", fs=fs_hz, output="sos")
    return sosfiltfilt(sos, x, axis=0)
