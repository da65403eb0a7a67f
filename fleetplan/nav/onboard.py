"""The on-board navigation filter: the paper's 4-state EKF (eq. 14–21) grown to survive real errors.

States (local NED about the plan origin, SI):

    0 N, 1 E        position, m                                   (eq. 18: N, E)
    2 psi           true heading, rad                             (eq. 18: psi)
    3 rho           heading rate not explained by the gyro, rad/s: the gyro's bias (negated)
                    when the log has an IMU, the yaw rate itself when it has none
    4 k             water speed / speed-from-RPM (RPM fit scale error; replaces eq. 16's s)
    5 cN, 6 cE      water current, m/s
    7 b             compass error: compass = psi - declination + b (+ deviation near the ship)
    8 kappa         assumed / true sound speed: every range is kappa times the geometric one

Process (eq. 14–15 and 19 with the current and scale added; Euler step, mid-interval heading):
    N' = N + dt (k u cos(theta) cos(psi_m) + cN),  E' = E + dt (k u cos(theta) sin(psi_m) + cE)
    psi' = psi + dpsi_gyro + rho dt,  psi_m = psi + (dpsi_gyro + rho dt) / 2
where u is the speed from RPM (a control input, as the paper's s measurement), theta the pitch
and dpsi_gyro the heading change integrated from the gyro (eq. 23, third row). Random walks on
the other states. Measurements (eq. 21): slant ranges with the round trip modelled
(`fleetplan.nav.ranging`), compass, GPS at the surface. Covariance by eq. 5, gain and update by
eq. 9–11 with scalar updates; the replies of one interrogation are taken together, shortest
first, through one-sided outlier gates (`fleetplan.nav.gating`; docs/navigation.md).

Two ways to use it, the same code:
- pure: `predict(state, dt, controls, cfg) -> NavState` and `update_*(state, ...) -> (NavState, Gate)`
  on a frozen `NavState`;
- event-driven: `OnboardFilter(cfg).process(SensorReading)` then `.estimate()` (the agent), and
  `run_onboard(log)` replays a `VehicleLog` through it in time order (the `fleetplan nav` command).
Causal by construction: readings are processed in time order and nothing looks ahead.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from fleetplan.errors import UserError
from fleetplan.geodesy import Origin, geodetic_to_ned
from fleetplan.nav.gating import Gate, consistent, range_gate, two_sided_gate
from fleetplan.nav.ranging import (DEFAULT_SOUND_SPEED_MPS, predict_round_trip,
                                   reply_time_offset_s, trilaterate)
from fleetplan.vehicle_io import SensorReading, arrival_order

N, E, PSI, RHO, K, CN, CE, B, KAPPA = range(9)
NX = 9
TWO_PI = 2.0 * math.pi
_I = np.eye(NX)


_remainder = math.remainder


def wrap(a: float) -> float:
    return _remainder(a, TWO_PI)


@dataclass(frozen=True)
class OnboardConfig:
    """Noise and gate settings. Defaults fit a small AUV with the paper's sensors (section III.A)."""

    declination_deg: float = 0.0            # true = magnetic + declination
    sound_speed_mps: float = DEFAULT_SOUND_SPEED_MPS   # what the modem assumed
    turnaround_s: float = 0.0               # transponder turnaround already removed by the modem
    range_stamp: str = "receive"            # or "send" (see fleetplan.nav.ranging)
    # measurement noise (1 sigma)
    compass_sigma_deg: float = 0.5          # paper: +-0.5 deg when compensated
    compass_near_ship_sigma_deg: float = 8.0  # paper Fig. 9: +-10 deg beside a steel piling
    ship_near_m: float = 30.0               # a moving transponder this close: the ship is near
    field_anomaly_nT: float = 1500.0        # |B| this far from the ambient: distrust the compass
    range_sigma_m: float = 0.25
    range_sigma_frac: float = 0.002         # grows with range (timing jitter, refraction)
    gps_sigma_m: float = 3.0
    gps_max_depth_m: float = 0.5
    speed_sigma_mps: float = 0.05           # speed-from-RPM noise per reading
    speed_sample_s: float = 0.25            # its reading interval (turns it into a density)
    # process noise, spectral densities (variance per second)
    q_pos_m2ps: float = 2e-3                # unmodelled motion (waves, sideslip)
    q_heading_gyro: float = (0.002) ** 2    # gyro angle random walk, rad^2/s
    q_heading_free: float = (0.002) ** 2
    q_rho_gyro: float = (2e-5) ** 2         # gyro bias drift, (rad/s)^2/s
    q_rho_free: float = (0.04) ** 2         # yaw acceleration without a gyro, (rad/s^2)^2 s
    q_scale: float = (1e-4) ** 2
    q_current: float = (1.5e-3) ** 2        # currents change over minutes
    q_bias: float = (2e-5) ** 2
    q_kappa: float = (1e-5) ** 2
    # priors
    unknown_position_sigma_m: float = 100.0
    initial_north_m: float | None = None    # the agent knows where it was launched
    initial_east_m: float | None = None
    initial_sigma_m: float = 3.0
    heading_sigma_deg: float = 3.0
    gyro_bias_sigma_dps: float = 0.05
    yaw_rate_sigma_dps: float = 5.0
    scale_sigma: float = 0.10
    current_sigma_mps: float = 0.3
    bias_sigma_deg: float = 3.0
    kappa_sigma: float = 0.01
    default_depth_m: float = 0.0            # when the log has no depth sensor
    # gates
    range_long_sigma: float = 3.0
    range_short_sigma: float = 25.0         # only absurdly short replies are refused ...
    range_short_inflate_sigma: float = 3.0  # ... shorter than this: the estimate is off
    range_cap_std_m: float = 1.0
    reacquire_after: int = 3                # consecutive rejections of a transponder that agree ...
    reacquire_spread_m: float = 1.5         # ... within this: accept (a real offset)
    lost_after_rejects: int = 8             # this many rejected replies in a row: inflate position
    lost_std_m: float = 15.0                # position std beyond this: gate on the full covariance
    compass_gate_sigma: float = 4.0
    compass_reacquire: int = 12
    gps_gate_sigma: float = 5.0
    ping_window_s: float = 0.5              # replies this close to the first are one interrogation
    fix_window_s: float = 2.0               # replies this close in time form one trilateration
    beacon_max_age_s: float = 10.0          # a moving transponder's last report may be this old
    ship_transponders: tuple[tuple[str, float, float, float], ...] = ()  # (id, x, y, z) ship frame
    # a moving transponder placed by extrapolating its last reports is uncertain by this
    # fraction of the distance it moved since the last one (its unmodelled turn and speed change)
    beacon_extrapolation_frac: float = 0.2

    def __post_init__(self) -> None:
        # derived once: hashing a config on every step would cost more than the step
        object.__setattr__(self, "_q_gyro", _q_density(self, True))
        object.__setattr__(self, "_q_free", _q_density(self, False))
        object.__setattr__(self, "_qdt_gyro", {})   # dt -> _q_gyro * dt (see `_q_times_dt`)
        object.__setattr__(self, "_qdt_free", {})


def paper_config(base: OnboardConfig | None = None) -> OnboardConfig:
    """The paper's filter (eq. 14–21) in this code: the added states pinned at their nominal
    values (no current, exact RPM fit, unbiased compass, exact sound speed) and every reply
    believed (no gates). For comparisons: what each added state and test buys."""
    base = base or OnboardConfig()
    return replace(base, scale_sigma=0.0, current_sigma_mps=0.0, bias_sigma_deg=0.0,
                   kappa_sigma=0.0, q_scale=0.0, q_current=0.0, q_bias=0.0, q_kappa=0.0,
                   range_long_sigma=math.inf, range_short_sigma=math.inf,
                   compass_gate_sigma=math.inf, ship_near_m=0.0, field_anomaly_nT=math.inf)


class Controls(NamedTuple):
    """What drives the prediction over one interval (zero-order hold of the latest readings)."""

    speed_mps: float = 0.0     # speed from RPM
    cos_pitch: float = 1.0
    dpsi_gyro_rad: float = 0.0  # heading change integrated from the gyro over the interval
    has_gyro: bool = False


class NavState(NamedTuple):
    """The filter's state: immutable (a NamedTuple is the cheapest frozen value in Python);
    functions return new arrays and never write into these."""

    t: float
    x: np.ndarray   # (9,)
    P: np.ndarray   # (9, 9)

    def std(self, i: int) -> float:
        return math.sqrt(max(self.P.item(i, i), 0.0))


class NavEstimate(NamedTuple):
    t: float
    north_m: float
    east_m: float
    depth_m: float
    heading_deg: float         # true, [0, 360)
    speed_mps: float           # over ground
    water_speed_mps: float
    current_north_mps: float
    current_east_mps: float
    north_std_m: float
    east_std_m: float
    heading_std_deg: float
    vel_north_mps: float
    vel_east_mps: float
    speed_scale: float
    compass_bias_deg: float
    range_scale: float
    fixed: bool                # position has been fixed (GPS, ranges or a given start)


def initial_state(t: float, heading_rad: float, cfg: OnboardConfig, *, north_m: float = 0.0,
                  east_m: float = 0.0, pos_sigma_m: float | None = None,
                  has_gyro: bool = False) -> NavState:
    x = np.zeros(NX)
    x[N], x[E], x[PSI], x[K], x[KAPPA] = north_m, east_m, wrap(heading_rad), 1.0, 1.0
    ps = cfg.unknown_position_sigma_m if pos_sigma_m is None else pos_sigma_m
    rho_sigma = math.radians(cfg.gyro_bias_sigma_dps if has_gyro else cfg.yaw_rate_sigma_dps)
    P = np.diag([ps ** 2, ps ** 2, math.radians(cfg.heading_sigma_deg) ** 2, rho_sigma ** 2,
                 cfg.scale_sigma ** 2, cfg.current_sigma_mps ** 2, cfg.current_sigma_mps ** 2,
                 math.radians(cfg.bias_sigma_deg) ** 2, cfg.kappa_sigma ** 2])
    return NavState(t, x, P)


def ground_velocity(state: NavState, u: Controls) -> tuple[float, float]:
    _, _, psi, _, k, cn, ce, _, _ = state.x.tolist()
    v = k * u.speed_mps * u.cos_pitch
    return v * math.cos(psi) + cn, v * math.sin(psi) + ce


def _q_density(cfg: OnboardConfig, has_gyro: bool) -> np.ndarray:
    """Diagonal process-noise densities (variance per second) of eq. 5's L Q L', as a matrix."""
    return np.diag([cfg.q_pos_m2ps, cfg.q_pos_m2ps,
                    cfg.q_heading_gyro if has_gyro else cfg.q_heading_free,
                    cfg.q_rho_gyro if has_gyro else cfg.q_rho_free,
                    cfg.q_scale, cfg.q_current, cfg.q_current, cfg.q_bias, cfg.q_kappa])


_QDT_CACHE_SIZE = 16


def _q_times_dt(cfg: OnboardConfig, has_gyro: bool, dt: float) -> np.ndarray:
    """cfg's process-noise densities times dt, remembered for the few intervals that recur
    (the 4 Hz sensors' 0.25 s): the same product, once. Read-only: callers add it, never
    write into it."""
    cache = cfg._qdt_gyro if has_gyro else cfg._qdt_free
    qdt = cache.get(dt)
    if qdt is None:
        qdt = (cfg._q_gyro if has_gyro else cfg._q_free) * dt
        if len(cache) < _QDT_CACHE_SIZE:
            cache[dt] = qdt
    return qdt


def predict(state: NavState, dt: float, u: Controls, cfg: OnboardConfig) -> NavState:
    """Propagate by dt (eq. 5–6 with the model of eq. 14–19 extended; see the module docstring)."""
    return _predict(state, dt, u.speed_mps, u.cos_pitch, u.dpsi_gyro_rad, u.has_gyro, cfg)


_new_tuple = tuple.__new__     # NavState(t, x, P) without its generated __new__'s extra call


def _predict(state: NavState, dt: float, speed_mps: float, cos_pitch: float, dpsi_gyro_rad: float,
             has_gyro: bool, cfg: OnboardConfig) -> NavState:
    """`predict` on the controls' fields (the filter's own loop: no Controls built per step)."""
    if dt <= 0.0:
        return state
    # the state as floats: the same double arithmetic as on the array's elements, without
    # numpy's cost per element
    n, e, psi, rho, k, cn, ce, b, kappa = state.x.tolist()
    dpsi = dpsi_gyro_rad + rho * dt
    psim = psi + 0.5 * dpsi
    c, s = math.cos(psim), math.sin(psim)
    uc = speed_mps * cos_pitch
    v = k * uc
    xn = np.array((n + dt * (v * c + cn),            # eq. 14 (+ current)
                   e + dt * (v * s + ce),            # eq. 15 (+ current)
                   _remainder(psi + dpsi, TWO_PI),   # eq. 17 (`wrap`), driven by the gyro when there is one
                   rho, k, cn, ce, b, kappa))
    F = _I.copy()                                  # eq. 7: identity but for these entries
    hdt = 0.5 * dt * dt
    F[N, PSI] = -dt * v * s
    F[N, RHO] = -hdt * v * s
    F[N, K] = dt * uc * c
    F[N, CN] = dt
    F[E, PSI] = dt * v * c
    F[E, RHO] = hdt * v * c
    F[E, K] = dt * uc * s
    F[E, CE] = dt
    F[PSI, RHO] = dt
    # eq. 5 with L Q L' (eq. 8): white noise on each state, plus the speed reading's noise
    # along track (position is driven by it). np.dot: the same BLAS dgemm calls as `@` (the
    # same bits), without the ufunc machinery's cost per call on a 9x9
    Pn = np.dot(np.dot(F, state.P), F.T)
    qdt = (cfg._qdt_gyro if has_gyro else cfg._qdt_free).get(dt)     # `_q_times_dt`'s cache, read here
    Pn += qdt if qdt is not None else _q_times_dt(cfg, has_gyro, dt)
    q_speed = (k * cfg.speed_sigma_mps) ** 2 * cfg.speed_sample_s * dt
    item = Pn.item
    Pn[N, N] = item(N, N) + q_speed * c * c
    Pn[E, E] = item(E, E) + q_speed * s * s
    Pn[N, E] = Pn[E, N] = item(N, E) + q_speed * c * s
    return _new_tuple(NavState, (state.t + dt, xn, Pn))


def _scalar_update(state: NavState, h: np.ndarray | None, innovation: float, r: float,
                   ph: np.ndarray | None = None, s: float | None = None) -> NavState:
    """eq. 9–11 for one scalar measurement (`ph` = P h and `s` = h' P h + r when known)."""
    P = state.P
    if ph is None:
        ph = np.dot(P, h)           # as P @ h, bit for bit (see `predict`)
    if s is None:
        s = float(np.dot(h, ph)) + r
    x = state.x + ph * (innovation / s)                     # eq. 9–10
    x[PSI] = wrap(x.item(PSI))
    # eq. 11 as P - K S K' (symmetric), in one buffer: the outer product, scaled, subtracted
    Pn = ph[:, None] * ph
    Pn *= 1.0 / s
    np.subtract(P, Pn, out=Pn)
    return _new_tuple(NavState, (state.t, x, Pn))


def update_range(state: NavState, range_m: float, beacon_ned: tuple[float, float, float],
                 depth_m: float, u: Controls, cfg: OnboardConfig, *,
                 capped: bool = True, travel_s: float | None = None, age_s: float = 0.0,
                 test_only: bool = False, beacon_sigma_m: float = 0.0,
                 moving: bool = False) -> tuple[NavState, Gate]:
    """One transponder reply (eq. 21, with the round trip and the sound-speed scale).

    `age_s`: the reply was stamped this long before the state's time (replies of one ping are
    taken together after the last arrives); the vehicle was then v * age_s back along its way.
    `beacon_sigma_m`: the transponder's own position uncertainty (a moving one, placed from
    reports), added to the range noise. `moving`: a reply much shorter than predicted from a
    moving transponder is refused ("short_moving") rather than believed: it more likely says
    the transponder is misplaced than that the vehicle is.
    """
    vn, ve = ground_velocity(state, u)
    x = state.x
    pred = predict_round_trip(x.item(N) - vn * age_s, x.item(E) - ve * age_s, depth_m,
                              vn, ve, *beacon_ned,
                              kappa=x.item(KAPPA), sound_speed_mps=cfg.sound_speed_mps,
                              turnaround_s=cfg.turnaround_s, stamp=cfg.range_stamp,
                              travel_s=travel_s)
    h = np.array((pred.d_north, pred.d_east, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pred.d_kappa))
    ph = np.dot(state.P, h)         # as P @ h, bit for bit (see `predict`)
    r = (cfg.range_sigma_m + cfg.range_sigma_frac * range_m) ** 2 + beacon_sigma_m * beacon_sigma_m
    y = range_m - pred.range_m
    hph = float(np.dot(h, ph))
    gate = range_gate(y, hph, r, long_sigma=cfg.range_long_sigma,
                      short_sigma=cfg.range_short_sigma,
                      cap_state_std_m=cfg.range_cap_std_m if capped else math.inf)
    if not gate.accepted or test_only:
        return state, gate
    if y < 0.0 and y * y > cfg.range_short_inflate_sigma ** 2 * (hph + r):
        if moving:
            return state, gate._replace(accepted=False, reason="short_moving")
        # multipath cannot make a reply short: a reply this much shorter than predicted says
        # the estimate is off (an outlier taken earlier, a long gap): widen, then believe it
        state = inflate_position(state, abs(y))
        ph = np.dot(state.P, h)
        gate = gate._replace(reason="short_inflated")
    return _scalar_update(state, h, y, r, ph), gate


def update_compass(state: NavState, heading_mag_rad: float, sigma_rad: float,
                   cfg: OnboardConfig, *, gate: bool = True,
                   with_bias: bool = True) -> tuple[NavState, Gate]:
    """eq. 21's compass row, on true heading plus the compass's own error state."""
    x = state.x
    y = wrap(heading_mag_rad - (x.item(PSI) - math.radians(cfg.declination_deg) + x.item(B)))
    # h = e_psi + e_b: P h and h' P h are column and element sums (exact, as the products)
    P = state.P
    r = sigma_rad * sigma_rad
    if with_bias:
        ph = P[:, PSI] + P[:, B]
        s = (ph.item(PSI) + ph.item(B)) + r
    else:  # treat b as a known constant for this reading: only psi may move
        r += P.item(B, B)
        ph = P[:, PSI].copy()
        s = ph.item(PSI) + r
    g = two_sided_gate(y, s, cfg.compass_gate_sigma) if gate else Gate(True, y / math.sqrt(s), "")
    if not g.accepted:
        return state, g
    return _scalar_update(state, None, y, r, ph, s), g


def update_position(state: NavState, north_m: float, east_m: float, sigma_m: float,
                    gate_sigma: float = math.inf) -> tuple[NavState, Gate]:
    """A position fix (GPS at the surface): two scalar updates, gated on the larger distance."""
    x = state.x
    yn, ye = north_m - x[N], east_m - x[E]
    r = sigma_m * sigma_m
    dn = yn / math.sqrt(state.P[N, N] + r)
    de = ye / math.sqrt(state.P[E, E] + r)
    if max(abs(dn), abs(de)) > gate_sigma:
        return state, Gate(False, max(dn, de, key=abs), "long")
    h = np.zeros(NX)
    h[N] = 1.0
    st = _scalar_update(state, h, yn, r)
    h = np.zeros(NX)
    h[E] = 1.0
    st = _scalar_update(st, h, east_m - st.x[E], r)
    return st, Gate(True, max(dn, de, key=abs), "")


def inflate_position(state: NavState, sigma_m: float) -> NavState:
    """Add sigma_m^2 of position uncertainty (the estimate has been found wrong)."""
    P = state.P.copy()
    P[N, N] += sigma_m * sigma_m
    P[E, E] += sigma_m * sigma_m
    return NavState(state.t, state.x, P)


def reset_position(state: NavState, north_m: float, east_m: float, sigma_m: float) -> NavState:
    """Start over in position (first fix, or after being lost): forget position correlations."""
    x = state.x.copy()
    x[N], x[E] = north_m, east_m
    P = state.P.copy()
    P[[N, E], :] = 0.0
    P[:, [N, E]] = 0.0
    P[N, N] = P[E, E] = sigma_m * sigma_m
    return NavState(state.t, x, P)


class _BeaconTrack:
    """Reported positions of one transponder, causal: only what has arrived so far."""

    __slots__ = ("t", "n", "e", "d", "s", "fixed")

    def __init__(self) -> None:
        self.t: list[float] = []
        self.n: list[float] = []
        self.e: list[float] = []
        self.d: list[float] = []
        self.s: list[float] = []        # each report's own position uncertainty (1 sigma, m)
        self.fixed = False

    def add(self, t: float, n: float, e: float, d: float, sigma_m: float = 0.0) -> None:
        if self.t and t < self.t[-1]:
            return  # late report of a moving transponder: ignore
        if self.t and t == self.t[-1]:
            # a second report for the same instant replaces the first: kept both, the track
            # would have dt = 0 there and hold the transponder still instead of extrapolating
            self.n[-1], self.e[-1], self.d[-1], self.s[-1] = n, e, d, sigma_m
            return
        self.t.append(t)
        self.n.append(n)
        self.e.append(e)
        self.d.append(d)
        self.s.append(sigma_m)
        if len(self.t) > 64:  # keep the recent past only: the agent runs for hours
            del self.t[:32], self.n[:32], self.e[:32], self.d[:32], self.s[:32]

    @property
    def moving(self) -> bool:
        return not self.fixed and len(self.t) >= 2

    def sigma_at(self, t: float, frac: float) -> float:
        """Position uncertainty at t (after `at` gave a position): the report's own, plus
        `frac` of the distance the transponder moved since its last report (extrapolated)."""
        if not self.moving:
            return self.s[-1] if self.s else 0.0
        ts = self.t
        dt = ts[-1] - ts[-2]
        if t <= ts[-1] or dt <= 0.0:
            return self.s[-1]
        speed = math.hypot(self.n[-1] - self.n[-2], self.e[-1] - self.e[-2]) / dt
        return math.hypot(self.s[-1], frac * speed * (t - ts[-1]))

    def at(self, t: float, max_age_s: float) -> tuple[float, float, float] | None:
        if self.fixed or len(self.t) == 1:
            return self.n[-1], self.e[-1], self.d[-1]
        ts = self.t
        if t >= ts[-1]:
            if t - ts[-1] > max_age_s:
                return None
            i = len(ts) - 2               # extrapolate on the last report's velocity
        elif t <= ts[0]:
            return None
        else:
            i = len(ts) - 2
            while ts[i] > t:
                i -= 1
        dt = ts[i + 1] - ts[i]
        a = (t - ts[i]) / dt if dt > 0 else 1.0
        return (self.n[i] + a * (self.n[i + 1] - self.n[i]),
                self.e[i] + a * (self.e[i + 1] - self.e[i]),
                self.d[i] + a * (self.d[i + 1] - self.d[i]))


@dataclass
class _FieldReference:
    """The ambient total field as a robust running median of 5-s samples over ten minutes."""

    samples: list = field(default_factory=list)
    next_t: float = -math.inf
    ref_nT: float | None = None

    def anomaly(self, t: float, total_nT: float) -> float:
        if t >= self.next_t:
            self.samples.append(total_nT)
            if len(self.samples) > 120:
                del self.samples[0]
            self.ref_nT = float(np.median(self.samples))
            self.next_t = t + 5.0
        return abs(total_nT - self.ref_nT) if self.ref_nT is not None else 0.0


# what `OnboardFilter.process_columns` reads in place: stream -> (kind, its columns)
_ROW, _IMU, _COMPASS, _ATTITUDE, _DEPTH, _SPEED = "row", "imu", "compass", "attitude", "depth", "speed"
_IN_PLACE = {"imu": (_IMU, "wy", "wz"), "compass": (_COMPASS, "heading_deg", None),
             "attitude": (_ATTITUDE, "roll_deg", "pitch_deg"), "depth": (_DEPTH, "depth_m", None),
             "speed": (_SPEED, "speed_mps", None)}


def _column_plan(stream: str, names: tuple) -> tuple:
    """(kind, where the t column and the first and second value columns are) for a block of
    `stream` with columns `names`; kind _ROW: row by row through `process`."""
    spec = _IN_PLACE.get(stream)
    if spec is None or "t" not in names or any(c is not None and c not in names for c in spec[1:]):
        return _ROW, 0, 0, 0      # `process` has the last word (and the KeyError)
    kind, a, b = spec
    return kind, names.index("t"), names.index(a), names.index(b) if b is not None else 0


class OnboardFilter:
    """Event-driven EKF: feed `SensorReading`s in time order, read `estimate()` at any point.

    Streams used: compass, speed, depth, attitude, imu, ranges, beacons, gps, mag (for the
    compass's trust), ship (with `cfg.ship_transponders`). Others are ignored.
    Faults are counted in `stats` (dropped, rejected, unknown transponder ...), never raised.
    """

    def __init__(self, cfg: OnboardConfig | None = None, origin: Origin | None = None) -> None:
        self.cfg = cfg or OnboardConfig()
        self.origin = origin
        self.state: NavState | None = None
        self.fixed = False
        self.stats: Counter = Counter()
        self._speed = 0.0
        self._pitch = 0.0
        self._roll = 0.0
        # the attitude's trigonometry, once per attitude reading rather than per 20 Hz gyro one
        self._sin_roll, self._cos_roll, self._cos_pitch, self._gyro_div = 0.0, 1.0, 1.0, 1.0
        self._depth = self.cfg.default_depth_m
        self._depth_known = False
        self._gyro_rate: float | None = None
        self._gyro_t = 0.0
        self._dpsi = 0.0
        self._beacons: dict[str, _BeaconTrack] = {}
        self._fix_buffer: list[tuple[float, float, float, float, float]] = []
        self._rejects: dict[str, list[float]] = {}
        self._ping: list[tuple] = []     # replies of the current interrogation, not yet used
        self._reject_run = 0
        self._compass_rejects = 0
        self._field = _FieldReference()
        self._field_anomaly = 0.0
        self._handlers: dict = {}
        self._plans: dict = {}           # (stream, column names) -> how process_columns reads them
        if self.cfg.initial_north_m is not None and self.cfg.initial_east_m is not None:
            self._pending_start = (self.cfg.initial_north_m, self.cfg.initial_east_m)
        else:
            self._pending_start = None

    # -- inputs -----------------------------------------------------------------------------
    def controls(self) -> Controls:
        return _new_tuple(Controls, (self._speed, self._cos_pitch, self._dpsi, self._gyro_rate is not None))

    def _advance(self, t: float) -> None:
        st = self.state
        rate = self._gyro_rate
        if rate is not None:
            self._dpsi += rate * (t - self._gyro_t)
            self._gyro_t = t
        # predict(st, dt, self.controls(), cfg), on the controls' fields
        self.state = _predict(st, t - st.t, self._speed, self._cos_pitch, self._dpsi, rate is not None,
                              self.cfg)
        self._dpsi = 0.0

    def set_beacon(self, beacon: str, north_m: float, east_m: float, depth_m: float,
                   t: float = 0.0, fixed: bool = False, sigma_m: float = 0.0) -> None:
        track = self._beacons.setdefault(str(beacon), _BeaconTrack())
        track.add(t, north_m, east_m, depth_m, sigma_m)
        track.fixed = track.fixed or fixed

    def place_beacons(self, t: float, placements) -> None:
        """`process` of one "beacons" reading at t per (id, north, east, depth, sigma) in
        `placements`, in order (the agent placing the ship's transponders from its fit),
        without building a reading and its dict for each."""
        if type(placements) is not list:
            placements = list(placements)
        if not placements:
            return
        # `process` catches up before each reading; all are at t, so after the first the
        # ping window and the state's time are settled and the later catch-ups do nothing
        self._catch_up(t)
        beacons = self._beacons
        for beacon, north_m, east_m, depth_m, sigma_m in placements:
            track = beacons.get(beacon) if type(beacon) is str else None
            if track is None:
                self.set_beacon(beacon, float(north_m), float(east_m), float(depth_m), t,
                                sigma_m=float(sigma_m or 0.0))
            else:               # `set_beacon` on a known track, without a new one built per call
                track.add(t, float(north_m), float(east_m), float(depth_m), float(sigma_m or 0.0))

    def process(self, reading: SensorReading) -> None:
        stream, row = reading
        t = float(row["t"])
        if stream == "imu":       # 20 Hz, most of the readings: integrated, no predict
            self._on_imu(t, row)
            return
        handler = self._handlers.get(stream)
        if handler is None:
            handler = getattr(self, "_on_" + stream, None)
            if handler is None:
                self.stats["ignored_" + stream] += 1
                return
            self._handlers[stream] = handler
        self._catch_up(t)
        handler(t, row)

    def _catch_up(self, t: float) -> None:
        """Before a reading at t: the ping group whose window t closes is used, and the state is
        predicted to t."""
        if self._ping and t - self._ping[0][0] > self.cfg.ping_window_s:
            self._flush_ping()
        if self.state is not None and t > self.state.t:
            self._advance(t)

    def process_columns(self, blocks, arrival: tuple | None = None) -> None:
        """`process` every row of `blocks` in order of arrival, without building a reading (a
        SensorReading and its dict) per row: the same arithmetic in the same order as `process`
        on each of `fleetplan.vehicle_io.readings_from(blocks)`.

        `blocks`: [(stream, column names, columns)], several streams over one stretch of time
        as `sim_stub.world.World._take` hands them over; `arrival`: their `arrival_order`
        (computed here when not given). The 20 Hz gyro and the 4 Hz compass, attitude, depth
        and speed (nine readings in ten) are read from their columns in place; the rest
        (ranges, transponders, the ship, GPS) go through `process` row by row.
        """
        order, owner, first = arrival if arrival is not None else arrival_order(blocks)
        known = self._plans
        plans = []
        for stream, names, cols in blocks:
            key = (stream, names if type(names) is tuple else tuple(names))   # lists from JSON
            plan = known.get(key)
            if plan is None:
                plan = known[key] = _column_plan(stream, key[1])
            kind, i, a, b = plan
            plans.append((kind, cols[i], cols[a], cols[b]) if kind is not _ROW else plan)
        window = self.cfg.ping_window_s
        p, m = 0, len(order)
        while p < m:
            k = order[p]
            p += 1
            b = owner[k]
            kind, tc, c1, c2 = plans[b]
            r = k - first[b]
            if kind is _ROW:
                stream, names, cols = blocks[b]
                self.process(SensorReading(stream, dict(zip(names, [c[r] for c in cols]))))
                continue
            if kind is _IMU:
                # `_on_imu` over the gyro's rows that arrive one after another (four or five
                # between the 4 Hz readings): nothing else moves the state meanwhile
                end, stop = k + 1, first[b] + len(tc)
                while p < m and end < stop and order[p] == end:
                    end += 1
                    p += 1
                self._gyro_rows(tc, c1, c2, r, r + end - k)
                continue
            t = float(tc[r])
            # `_catch_up(t)` written out: a call per reading saved on the most frequent path
            if self._ping and t - self._ping[0][0] > window:
                self._flush_ping()
            st = self.state
            if st is not None and t > st.t:
                self._advance(t)
            if kind is _COMPASS:
                self._compass(t, float(c1[r]))
            elif kind is _ATTITUDE:
                self._attitude(float(c1[r]), float(c2[r]))
            elif kind is _DEPTH:
                self._depth = float(c1[r])
                self._depth_known = True
            else:
                self._speed = float(c1[r])

    def _on_speed(self, t, row):
        self._speed = float(row["speed_mps"])

    def _on_depth(self, t, row):
        self._depth = float(row["depth_m"])
        self._depth_known = True

    def _on_attitude(self, t, row):
        self._attitude(float(row["roll_deg"]), float(row["pitch_deg"]))

    def _attitude(self, roll_deg: float, pitch_deg: float) -> None:
        self._roll = roll = math.radians(roll_deg)
        self._pitch = math.radians(pitch_deg)
        self._sin_roll, self._cos_roll = math.sin(roll), math.cos(roll)
        self._cos_pitch = math.cos(self._pitch)
        self._gyro_div = max(self._cos_pitch, 0.1)

    def _on_imu(self, t, row):
        self._gyro_rows((t,), (row["wy"],), (row["wz"],), 0, 1)

    def _gyro_rows(self, ts, wys, wzs, j0: int, j1: int) -> None:
        """Gyro rows j0..j1-1 (nothing else moving the state meanwhile): at each, integrate the
        previous rate up to its time, then hold its own (eq. 23, third row: the heading rate
        from the body rates, divided by cos(pitch))."""
        st = self.state
        st_t = st.t if st is not None else 0.0
        rate, gyro_t, dpsi = self._gyro_rate, self._gyro_t, self._dpsi
        sr, cr, div = self._sin_roll, self._cos_roll, self._gyro_div
        for j in range(j0, j1):
            t = float(ts[j])
            if rate is not None and st is not None:
                # max(gyro_t, st_t) as a conditional (the same value, NaN included): a call
                # saved on the 20 Hz path
                dpsi += rate * (t - (st_t if st_t > gyro_t else gyro_t))
            gyro_t = t
            rate = (float(wys[j]) * sr + float(wzs[j]) * cr) / div
        self._gyro_rate, self._gyro_t, self._dpsi = rate, gyro_t, dpsi

    # what `process` does with an "imu" reading, for a caller that has split the streams already
    # (the agent: no second dispatch for the most frequent reading)
    integrate_imu = _on_imu

    def _on_mag(self, t, row):
        total = math.sqrt(float(row["bx_nT"]) ** 2 + float(row["by_nT"]) ** 2
                          + float(row["bz_nT"]) ** 2)
        self._field_anomaly = self._field.anomaly(t, total)

    def _on_beacons(self, t, row):
        self.set_beacon(row["beacon"], float(row["north_m"]), float(row["east_m"]),
                        float(row["depth_m"]), t, sigma_m=float(row.get("sigma_m", 0.0) or 0.0))

    def _on_ship(self, t, row):
        if not self.cfg.ship_transponders:
            self.stats["ignored_ship"] += 1
            return
        h = math.radians(float(row["heading_deg"]))
        c, s = math.cos(h), math.sin(h)
        for tid, bx, by, bz in self.cfg.ship_transponders:
            self.set_beacon(tid, float(row["north_m"]) + c * bx - s * by,
                            float(row["east_m"]) + s * bx + c * by, bz, t)

    def _near_ship(self) -> bool:
        lim2 = self.cfg.ship_near_m ** 2
        xn, xe = self.state.x.item(N), self.state.x.item(E)
        for track in self._beacons.values():
            if track.fixed or len(track.t) < 2:
                continue
            if (track.n[-1] - xn) ** 2 + (track.e[-1] - xe) ** 2 < lim2:
                return True
        return False

    def _on_compass(self, t, row):
        self._compass(t, float(row["heading_deg"]))

    def _compass(self, t: float, heading_deg: float) -> None:
        cfg = self.cfg
        meas = math.radians(heading_deg)
        if self.state is None:
            start = self._pending_start
            self.state = initial_state(t, meas + math.radians(cfg.declination_deg), cfg,
                                       north_m=start[0] if start else 0.0,
                                       east_m=start[1] if start else 0.0,
                                       pos_sigma_m=cfg.initial_sigma_m if start else None,
                                       has_gyro=self._gyro_rate is not None)
            self.fixed = start is not None
            self._gyro_t = t
            self._dpsi = 0.0
            return
        sigma = math.radians(cfg.compass_sigma_deg)
        near = math.radians(cfg.compass_near_ship_sigma_deg)
        distrust = 0.0
        if self._field_anomaly > cfg.field_anomaly_nT:
            self.stats["compass_field_distrusted"] += 1
            distrust = near * min(self._field_anomaly / (4 * cfg.field_anomaly_nT), 1.0)
        if self._near_ship():
            self.stats["compass_ship_distrusted"] += 1
            distrust = near
        if distrust > 0.0 and self._gyro_rate is not None:
            return  # the gyro carries the heading past the ship; its deviation would only mislead
        sigma = math.hypot(sigma, distrust)
        force = self._compass_rejects >= cfg.compass_reacquire
        # a deviated compass must not teach the bias state (the deviation goes away again)
        self.state, gate = update_compass(self.state, meas, sigma if not force else max(sigma, near),
                                          cfg, gate=not force, with_bias=distrust == 0.0)
        if gate.accepted:
            self._compass_rejects = 0
            self.stats["compass_used"] += 1
        else:
            self._compass_rejects += 1
            self.stats["compass_rejected"] += 1

    def _on_gps(self, t, row):
        if self.state is None or self.origin is None:
            self.stats["gps_unused"] += 1
            return
        if self._depth_known and self._depth > self.cfg.gps_max_depth_m:
            self.stats["gps_submerged"] += 1
            return
        n, e, _ = geodetic_to_ned(float(row["lat"]), float(row["lon"]), self.origin)
        n, e = float(n), float(e)
        if not self.fixed or self._lost():
            self.state = reset_position(self.state, n, e, self.cfg.gps_sigma_m)
            self.fixed = True
            self.stats["gps_reset"] += 1
            return
        self.state, gate = update_position(self.state, n, e, self.cfg.gps_sigma_m,
                                           self.cfg.gps_gate_sigma)
        self.stats["gps_used" if gate.accepted else "gps_rejected"] += 1

    def _lost(self) -> bool:
        item = self.state.P.item       # the same doubles as P[N, N] and P[E, E], as floats
        return item(N, N) + item(E, E) > 2.0 * self.cfg.lost_std_m ** 2

    def _on_ranges(self, t, row):
        cfg = self.cfg
        beacon = str(row["beacon"])
        r = float(row["range_m"])
        track = self._beacons.get(beacon)
        if track is None:
            self.stats["range_unknown_beacon"] += 1
            return
        t_reply = t + reply_time_offset_s(r, cfg.sound_speed_mps, cfg.range_stamp, cfg.turnaround_s)
        pos = track.at(t_reply, cfg.beacon_max_age_s)
        if pos is None:
            self.stats["range_stale_beacon"] += 1
            return
        if self.state is None:
            self.stats["range_before_heading"] += 1
            return
        if not self.fixed:
            self._try_fix(t, r, pos)
            return
        tp = row.get("t_ping")
        travel = (t - float(tp)) if tp is not None and cfg.range_stamp == "receive" else None
        if self._ping and t - self._ping[0][0] > cfg.ping_window_s:
            self._flush_ping()
        moving = track.moving
        sig = track.sigma_at(t_reply, cfg.beacon_extrapolation_frac)
        self._ping.append((t, beacon, r, pos, travel, sig, moving))

    def _flush_ping(self) -> None:
        """Take one interrogation's replies together, shortest (relative to the prediction)
        first: multipath only lengthens a reply, so the direct ones tighten the estimate
        before the reflected ones are judged against it."""
        ping, self._ping = self._ping, []
        st, u, cfg = self.state, self.controls(), self.cfg
        if len(ping) > 1:
            def normalised(item):
                t, _, r, pos, travel, sig, moving = item
                _, g = update_range(st, r, pos, self._depth, u, cfg, capped=False,
                                    travel_s=travel, age_s=st.t - t, test_only=True,
                                    beacon_sigma_m=sig, moving=moving)
                return g.distance
            ping.sort(key=normalised)
        for t, beacon, r, pos, travel, sig, moving in ping:
            self._take_range(st.t - t, beacon, r, pos, travel, sig, moving)

    def _take_range(self, age_s, beacon, r, pos, travel, sig=0.0, moving=False) -> None:
        cfg = self.cfg
        capped = not self._lost()
        self.state, gate = update_range(self.state, r, pos, self._depth, self.controls(), cfg,
                                        capped=capped, travel_s=travel, age_s=age_s,
                                        beacon_sigma_m=sig, moving=moving)
        if gate.accepted:
            self._rejects.pop(beacon, None)
            self._reject_run = 0
            self.stats["range_used"] += 1
            if gate.reason:
                self.stats["range_" + gate.reason] += 1
            return
        self.stats["range_rejected_" + gate.reason] += 1
        self._reject_run += 1
        # a run of rejections that agree with each other is a real offset, not multipath:
        # the filter is off (after a long gap, or misled); take the reply on the full covariance
        history = self._rejects.setdefault(beacon, [])
        history.append(gate.innovation)
        del history[:-cfg.reacquire_after]
        if len(history) >= cfg.reacquire_after and consistent(history, cfg.reacquire_spread_m):
            self.state, gate = update_range(self.state, r, pos, self._depth, self.controls(),
                                            cfg, capped=False, travel_s=travel, age_s=age_s,
                                            beacon_sigma_m=sig)
            if gate.accepted:
                self._rejects.pop(beacon, None)
                self._reject_run = 0
                self.stats["range_reacquired"] += 1
                return
        if self._reject_run >= cfg.lost_after_rejects:
            # nothing agrees with the estimate any more: say so in the covariance
            grow = max(abs(v) for h in self._rejects.values() for v in h)
            self.state = inflate_position(self.state, grow)
            self._reject_run = 0
            self._rejects.clear()
            self.stats["range_lost_recovery"] += 1

    def _try_fix(self, t, r, pos):
        buf = [b for b in self._fix_buffer if t - b[0] <= self.cfg.fix_window_s]
        buf.append((t, r, *pos))
        self._fix_buffer = buf
        fix = trilaterate([(b[1], b[2], b[3], b[4]) for b in buf], self._depth)
        if fix is None or fix[2] > 2.0:
            return
        self.state = reset_position(self.state, fix[0], fix[1], max(1.0, 2.0 * fix[2]))
        self.fixed = True
        self._fix_buffer = []
        self.stats["range_fix"] += 1

    # -- output -----------------------------------------------------------------------------
    def estimate(self, t: float | None = None) -> NavEstimate | None:
        """The estimate after the readings so far; with `t` (later than the last reading),
        propagated to t without changing the filter (the agent's control tick)."""
        st = self.state
        if st is None:
            return None
        speed, cos_pitch = self._speed, self._cos_pitch     # the controls' fields (`controls`)
        if t is not None and t > st.t:
            rate = self._gyro_rate
            dpsi = self._dpsi if rate is None else self._dpsi + rate * (t - self._gyro_t)
            st = _predict(st, t - st.t, speed, cos_pitch, dpsi, rate is not None, self.cfg)
        # the state as floats once (the same doubles as its elements), then `ground_velocity`'s
        # arithmetic on them: one conversion instead of one per field; the three deviations
        # as `NavState.std` takes them
        n, e, psi, _, k, cn, ce, b, kappa = st.x.tolist()
        v = k * speed * cos_pitch
        vn, ve = v * math.cos(psi) + cn, v * math.sin(psi) + ce
        item, sqrt = st.P.item, math.sqrt
        std_n, std_e = sqrt(max(item(N, N), 0.0)), sqrt(max(item(E, E), 0.0))
        std_psi = sqrt(max(item(PSI, PSI), 0.0))
        return _new_tuple(NavEstimate, (st.t, n, e, self._depth, math.degrees(psi) % 360.0,
                                        math.hypot(vn, ve), k * speed, cn, ce, std_n, std_e,
                                        math.degrees(std_psi), vn, ve, k, math.degrees(b), kappa,
                                        self.fixed))


# -- batch replay -------------------------------------------------------------------------------
_PRIORITY = {"beacons": 0, "ship": 1, "attitude": 2, "depth": 3, "speed": 4, "imu": 5, "mag": 6,
             "compass": 7, "gps": 8, "ranges": 9}
NAV_COLUMNS = NavEstimate._fields   # nav.csv: CONTRACTS.md's five, then the extras


def config_for_log(log, base: OnboardConfig | None = None) -> OnboardConfig:
    """The log's own facts (declination, sound speed, range stamp) over `base`."""
    base = base or OnboardConfig()
    decl = log.declination_deg
    if decl is None:
        from fleetplan.geomag import declination_deg
        decl = declination_deg(log.origin.lat, log.origin.lon, log.epoch)
    stamp = str(log.meta_extra.get("range_time", base.range_stamp))
    return replace(base, declination_deg=float(decl),
                   sound_speed_mps=float(log.sound_speed_mps or base.sound_speed_mps),
                   range_stamp=stamp)


def log_events(log) -> list[SensorReading]:
    """Every reading of a log in time order (ties: controls before measurements)."""
    ts, pri, rows = [], [], []
    for stream, table in log.streams.items():
        if stream not in _PRIORITY:
            continue
        cols = list(table)
        n = len(table["t"])
        if stream == "beacons":
            ids = table["beacon"]
            counts = Counter(ids)
        arrays = [table[c] for c in cols]
        p = _PRIORITY[stream]
        for i in range(n):
            row = {c: (a[i] if a.dtype == object else float(a[i])) for c, a in zip(cols, arrays)}
            t = row["t"]
            if stream == "beacons" and counts[ids[i]] == 1:
                t = -math.inf   # a fixed transponder is surveyed beforehand: known from the start
                row["t"] = t
            ts.append(t)
            pri.append(p)
            rows.append(SensorReading(stream, row))
    order = sorted(range(len(ts)), key=lambda i: (ts[i], pri[i]))
    return [rows[i] for i in order]


def usable(log) -> None:
    """Raise UserError when a log cannot be navigated on board (the filter starts on a heading)."""
    from pathlib import Path

    if not log.has("compass"):
        raise UserError("the on-board filter needs compass.csv (t, heading_deg) to start",
                        path=Path(log.source) / "compass.csv")
    if log.has("ranges") and not log.has("beacons"):
        raise UserError("ranges.csv needs beacons.csv (the transponders' positions)",
                        path=Path(log.source) / "beacons.csv")


def output_stream(log) -> str | None:
    for s in ("compass", "speed", "depth", "imu"):
        if log.has(s):
            return s
    return None


def run_onboard(log, cfg: OnboardConfig | None = None) -> dict[str, np.ndarray]:
    """Replay a `VehicleLog` through `OnboardFilter`: one nav row per compass reading (or the
    log's main 4 Hz stream), after every reading at or before that time. Returns nav.csv columns
    plus `stats` counters under the key "_stats" (a dict, not a column)."""
    cfg = config_for_log(log, cfg)
    filt = OnboardFilter(cfg, origin=log.origin)
    out_stream = output_stream(log)
    events = log_events(log)
    rows: list[NavEstimate] = []
    pending = False
    for i, ev in enumerate(events):
        if ev.stream == "beacons" and ev.row["t"] == -math.inf:
            r = ev.row
            filt.set_beacon(r["beacon"], r["north_m"], r["east_m"], r["depth_m"], fixed=True)
        else:
            filt.process(ev)
        pending = pending or ev.stream == out_stream
        nxt = events[i + 1].row["t"] if i + 1 < len(events) else math.inf
        if pending and nxt > ev.row["t"]:
            pending = False
            est = filt.estimate()
            if est is not None:
                rows.append(est)
    data = np.asarray(rows, float).reshape(len(rows), len(NavEstimate._fields))
    table = {c: data[:, i].copy() for i, c in enumerate(NavEstimate._fields)}
    table["_stats"] = dict(filt.stats)  # type: ignore[assignment]
    return table
