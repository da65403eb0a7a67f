"""AUV dynamics, vectorised over vehicles: numpy arrays of state, fixed-step integration.

A reduced model of a ~1 m, 10 cm torpedo AUV (the paper's, sec. III-A), enough for depth and
heading control (eq. 1, eq. 2) to behave as they do at sea:
- surge: thrust ~ rpm|rpm| against quadratic drag, so steady speed is linear in rpm (the
  paper's linear RPM fit) and the response is first order with a speed-dependent lag;
- yaw: the rudder sets a yaw rate proportional to speed (a fixed turning radius per rudder
  angle) approached over a relaxation length, so the rudder does nothing when stopped;
- pitch: the elevator drives pitch rate ~ u^2 against metacentric restoring; depth rate is
  -u sin(pitch) plus a small positive buoyancy, which the integrator of eq. 1 must trim out;
- roll: a damped oscillator heeling in turns (~ u r) with a propeller-torque offset;
- random yaw/pitch/roll accelerations (turbulence, waves near the surface).
Euler rates are states; body rates for the gyros follow from them (inverse of eq. 24).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# rows of the history a step records (sensors interpolate these)
H_N, H_E, H_D, H_ROLL, H_PITCH, H_YAW, H_U, H_DROLL, H_DPITCH, H_DYAW, H_VN, H_VE, H_VD, \
    H_AN, H_AE, H_AD, H_RPM, H_CN, H_CE = range(19)
N_HIST = 19
G = 9.80665


@dataclass(frozen=True)
class AuvParams:
    k_thrust: float
    k_drag: float
    speed_per_rpm: float
    max_rpm: float
    max_rudder: float
    k_rudder: float          # yaw rate per (speed * rudder), 1/m
    yaw_relax_m: float
    max_elevator: float
    k_elevator: float
    pitch_relax_m: float
    pitch_restoring: float
    rise_mps: float
    max_pitch: float
    roll_w2: float
    roll_2zw: float
    heel_per_turn: float
    torque_roll: float
    sigma_yaw: float
    sigma_pitch: float
    sigma_roll: float

    @classmethod
    def from_params(cls, p: dict) -> "AuvParams":
        pr, st, dv, ro, di = p["propulsion"], p["steering"], p["diving"], p["roll"], p["disturbance"]
        k_drag = 1.0 / (2.0 * pr["surge_time_constant_s"] * pr["cruise_speed_mps"])
        w = 2 * np.pi / ro["natural_period_s"]
        return cls(k_thrust=k_drag * pr["speed_per_rpm"] ** 2, k_drag=k_drag,
                   speed_per_rpm=pr["speed_per_rpm"], max_rpm=pr["max_rpm"],
                   max_rudder=st["max_rudder_rad"],
                   k_rudder=1.0 / (st["turn_radius_m"] * st["max_rudder_rad"]),
                   yaw_relax_m=st["yaw_relax_length_m"], max_elevator=dv["max_elevator_rad"],
                   k_elevator=dv["pitch_per_elevator"], pitch_relax_m=dv["pitch_relax_length_m"],
                   pitch_restoring=dv["pitch_restoring_rad_s2"], rise_mps=dv["buoyancy_rise_mps"],
                   max_pitch=dv["max_pitch_rad"], roll_w2=w * w, roll_2zw=2 * ro["damping_ratio"] * w,
                   heel_per_turn=ro["heel_per_turn_s"], torque_roll=np.radians(ro["torque_roll_deg"]),
                   sigma_yaw=di["yaw_accel_rad_s2"], sigma_pitch=di["pitch_accel_rad_s2"],
                   sigma_roll=di["roll_accel_rad_s2"])


def expm_small(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: scaling and squaring of a Taylor series (numpy
    only: scipy.linalg costs a quarter of a second to import for one 2x2 matrix)."""
    norm = float(np.abs(a).sum(axis=1).max())
    s = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0 else 0
    m = a / (2 ** s)
    term = np.eye(len(a))
    out = term.copy()
    for k in range(1, 16):
        term = term @ m / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


class Fleet:
    """State of N vehicles; `step` advances all of them by dt with the actuators held.

    Integration is built to stay accurate at a coarse fixed step (0.1 s): surge is
    semi-implicit (stable at any step), the yaw-rate and pitch-rate relaxations are integrated
    exactly for the step (their time constants, L/u, are a few tenths of a second), and roll
    uses the exact discrete transition of its damped oscillator.

    The step is plain Python over vehicles: for a fleet of a handful, a numpy call on a
    7-element array costs more than the arithmetic it does (measured: 15 us against 35 us
    per step for seven vehicles).
    """

    def __init__(self, n: int, params: AuvParams, rng: np.random.Generator, dt: float) -> None:
        self.p = params
        self.n = n
        self.dt = float(dt)
        self.rng = rng
        self.rows = [(0.0,) * N_HIST for _ in range(n)]   # per vehicle, a tuple in history layout
        self.rpm = [0.0] * n
        self.rudder = [0.0] * n
        self.elevator = [0.0] * n
        self._thrust = [0.0] * n            # dt * k_thrust * rpm|rpm|
        self._r_gain = [0.0] * n            # steady yaw rate per unit speed
        self._q_gain = [0.0] * n            # steady pitch rate per unit speed
        self._noise: list = []
        self._k = 0
        w2, c = params.roll_w2, params.roll_2zw
        self._roll_A = tuple(float(v) for v in expm_small(np.array([[0.0, 1.0], [-w2, -c]]) * self.dt).ravel())
        p, dt = params, self.dt
        self._consts = (dt, dt * p.k_drag, -dt / p.yaw_relax_m, -dt / p.pitch_relax_m, dt * p.pitch_restoring,
                        p.max_pitch, p.rise_mps, p.torque_roll, p.heel_per_turn, 1.0 / dt, *self._roll_A)

    @property
    def x(self) -> np.ndarray:
        """(N_HIST, N) current state."""
        return np.array(self.rows, float).T

    def place(self, i: int, north: float, east: float, depth: float, heading_rad: float,
              speed: float = 0.0) -> None:
        x = [0.0] * N_HIST
        x[H_N], x[H_E], x[H_D], x[H_YAW], x[H_U] = north, east, max(depth, 0.0), heading_rad, speed
        x[H_VN], x[H_VE] = speed * math.cos(heading_rad), speed * math.sin(heading_rad)
        self.command(i, speed / self.p.speed_per_rpm, 0.0, 0.0)
        x[H_RPM] = self.rpm[i]
        self.rows[i] = tuple(x)

    def command(self, i: int, rpm: float, rudder: float, elevator: float) -> None:
        p = self.p
        # plain float clamps: np.clip on a scalar costs ~10 us each, and agents command at 4 Hz
        self.rpm[i] = n = _clamp(float(rpm), p.max_rpm)
        self.rudder[i] = _clamp(float(rudder), p.max_rudder)
        self.elevator[i] = _clamp(float(elevator), p.max_elevator)
        self._thrust[i] = self.dt * p.k_thrust * n * abs(n)
        self._r_gain[i] = p.k_rudder * self.rudder[i]
        self._q_gain[i] = -p.k_elevator * self.elevator[i]

    def stop(self, mask) -> None:
        for i in np.nonzero(mask)[0]:
            self.command(int(i), 0.0, 0.0, 0.0)

    def step(self, cn, ce) -> list[tuple]:
        """Advance one step with current (cn, ce): floats (uniform) or one per vehicle.

        Returns the new states, one tuple per vehicle in history layout."""
        uniform = not hasattr(cn, "__len__")
        cns = [cn] * self.n if uniform else [float(v) for v in cn]
        ces = [ce] * self.n if uniform else [float(v) for v in ce]
        if self._k >= len(self._noise):
            sig = np.array([self.p.sigma_yaw, self.p.sigma_pitch, self.p.sigma_roll]) * math.sqrt(self.dt)
            self._noise = (self.rng.standard_normal((2048, self.n, 3)) * sig).ravel().tolist()
            self._k = 0
        k0 = self._k
        self._k += 3 * self.n
        noise = self._noise
        dt, kd, ry, rp, pres, mp, rise, tr, hp, inv_dt, a00, a01, a10, a11 = self._consts
        exp, sin, cos = math.exp, math.sin, math.cos
        thrust, r_gain, q_gain, rpm = self._thrust, self._r_gain, self._q_gain, self.rpm
        rows = self.rows
        for i in range(self.n):
            # one tuple in, one tuple out: locals are the cheapest thing Python has
            (n, e, d, roll, pitch, yaw, u, droll, dpitch, dyaw, vn0, ve0, vd0,
             _an, _ae, _ad, _rpm, _cn, _ce) = rows[i]
            j = k0 + 3 * i
            cn, ce = cns[i], ces[i]
            ua = u if u >= 0.0 else -u
            u = (u + thrust[i]) / (1.0 + kd * ua)
            rs = r_gain[i] * u
            r = rs + (dyaw - rs) * exp(ry * ua) + noise[j]
            qs = q_gain[i] * u
            q = qs + (dpitch - qs) * exp(rp * ua) - pres * sin(pitch) + noise[j + 1]
            heel = tr + hp * u * r
            xr = roll - heel
            pr = droll + noise[j + 2]
            roll = a00 * xr + a01 * pr + heel
            droll = a10 * xr + a11 * pr
            yaw = yaw + dt * r
            pitch = pitch + dt * q
            pitch = mp if pitch > mp else (-mp if pitch < -mp else pitch)
            uc = u * cos(pitch)
            vn = uc * cos(yaw) + cn
            ve = uc * sin(yaw) + ce
            vd = -u * sin(pitch) - rise
            floor = -d * inv_dt                 # the surface stops a rising vehicle
            if vd < floor:
                vd = floor
            d = d + dt * vd
            rows[i] = (n + dt * vn, e + dt * ve, d if d > 0.0 else 0.0, roll, pitch, yaw, u, droll, q, r,
                       vn, ve, vd, (vn - vn0) * inv_dt, (ve - ve0) * inv_dt, (vd - vd0) * inv_dt,
                       rpm[i], cn, ce)
        return list(rows)


def _clamp(v: float, limit: float) -> float:
    """v limited to [-limit, limit]; NaN stays NaN (as np.clip leaves it)."""
    return limit if v > limit else (-limit if v < -limit else v)


def body_rates(roll, pitch, droll, dpitch, dyaw):
    """Body angular rates (p, q, r) from Euler rates: the inverse of eq. 24."""
    return body_rates_trig((np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)), droll, dpitch, dyaw)


def body_rates_trig(trig, droll, dpitch, dyaw):
    """`body_rates` from (sin roll, cos roll, sin pitch, cos pitch) already at hand."""
    sf, cf, st, ct = trig
    return droll - st * dyaw, cf * dpitch + sf * ct * dyaw, -sf * dpitch + cf * ct * dyaw
