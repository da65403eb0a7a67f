"""Intercept timing: when each grid point is measured, from the ship's *actual* track.

On a pass every vehicle flies one straight, level, constant-speed line in the world frame:
run-in, measure and run-out are collinear. In the ship frame (x to the bow, y to starboard,
origin at the ship's reference point) a vehicle at world position p(t) is at

    x(t) = (p(t) - s(t)) . u(psi(t)),   y(t) = (p(t) - s(t)) . r(psi(t))

where s(t) and psi(t) are the ship's interpolated position and heading and u, r its bow and
starboard unit vectors. With the ship at speed U and the vehicle at v, x falls at U + v
(reciprocal) or U - v (same: the ship overtakes). The formation's line is fitted to the ship's
real track over the measurement (least squares on the lateral offset y of the formation centre,
with x = 0 at the gate), so a ship that wanders or yaws a little leaves every lane as close to
its nominal offset as a straight line can be. Each grid point's time is where x(t) equals the
grid x, found on the real track, and its y is where the vehicle really is then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from fleetplan.errors import UserError
from fleetplan.formation import Formation, grid_x
from fleetplan.passes import PassWindow
from fleetplan.spec import SurveySpec
from fleetplan.track import LocalTrack

FINE_DT_S = 0.02       # ship-frame x is inverted on this grid: 0.1 m at 5 m/s closing speed
FIT_DT_S = 0.5
MARGIN_S = 1.0         # the measure leg starts this long before the first grid point
MIN_CLOSING_MPS = 0.3  # a `same` pass slower than this would take forever


def unit(theta_rad):
    """Unit vector (north, east) of heading theta (clockwise from north)."""
    return np.stack([np.cos(theta_rad), np.sin(theta_rad)], axis=-1)


def starboard(theta_rad):
    return np.stack([-np.sin(theta_rad), np.cos(theta_rad)], axis=-1)


def run_in_m(spec: SurveySpec) -> float:
    """The run-in flown: at least two turn radii, so a vehicle settles on its lane."""
    return max(spec.survey.run_in_m, 2.0 * spec.fleet.turn_radius_m)


def pass_speed(spec: SurveySpec, ship_speed_mps: float, *, index: int | None = None,
               path=None) -> float:
    """The vehicles' speed on a pass: cruise, or for `same` slow enough to be overtaken."""
    v_min, cruise, v_max = spec.fleet.speed_mps
    if spec.survey.direction == "reciprocal":
        return cruise
    v = float(np.clip(min(cruise, ship_speed_mps - 0.5), v_min, v_max))
    if ship_speed_mps - v < MIN_CLOSING_MPS:
        which = f"on pass {index} " if index is not None else ""
        raise UserError(f"direction 'same' needs the ship faster than the AUVs: the ship makes "
                        f"{ship_speed_mps:.2f} m/s {which}and the AUVs cannot go slower than "
                        f"{v_min:.2f} m/s (overtaking needs {MIN_CLOSING_MPS} m/s more)",
                        path=path, key="survey.direction")
    return v


def closing_speed(spec: SurveySpec, ship_speed_mps: float, v: float) -> float:
    return ship_speed_mps + v if spec.survey.direction == "reciprocal" else ship_speed_mps - v


def need_s(spec: SurveySpec, ship_speed_mps: float, *, path=None) -> tuple[float, float]:
    """Seconds of steady ship track needed (before, after) the gate for one pass."""
    v = pass_speed(spec, ship_speed_mps, path=path)
    rel = closing_speed(spec, ship_speed_mps, v)
    aft, fore = spec.survey.extent_m
    before = run_in_m(spec) / v + max(fore, 0.0) / rel + MARGIN_S + 2.0
    after = max(-aft, 0.0) / rel + spec.survey.run_out_m / v + MARGIN_S + 2.0
    return before, after


def ship_frame(track: LocalTrack, t: np.ndarray, pn: np.ndarray, pe: np.ndarray):
    """Ship-frame (x, y) of world points (pn, pe) at times t, from the real track."""
    sn, se, h = track.at(t)
    psi = np.radians(h)
    dn, de = pn - sn, pe - se
    return dn * np.cos(psi) + de * np.sin(psi), -dn * np.sin(psi) + de * np.cos(psi)


@dataclass(frozen=True, eq=False)
class PassGeometry:
    index: int
    window: PassWindow
    t_gate: float
    ship_heading_deg: float      # mean gyro heading over the measurement
    ship_speed_mps: float
    centre_ne: np.ndarray        # formation centre at t_gate
    heading_rad: float           # the formation's direction of travel (NED, clockwise from north)
    course_rad: float            # the ship's fitted course
    speed_mps: float             # the vehicles' speed on the pass
    t_run_in: float
    t_measure: float
    t_run_out: float
    t_end: float
    grid_lane: np.ndarray        # per grid point: lane index
    grid_x: np.ndarray
    grid_y: np.ndarray
    grid_t: np.ndarray
    lane_error_m: np.ndarray     # per lane: worst |y - nominal| over the measurement

    def centre_at(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        return self.centre_ne + self.speed_mps * (t - self.t_gate)[..., None] * unit(self.heading_rad)

    def vehicle_at(self, t, y_m: float) -> np.ndarray:
        """World (north, east) of the vehicle on the lane at ship-frame offset y_m."""
        return self.centre_at(t) + y_m * starboard(self.course_rad)


def _fit_line(track: LocalTrack, t_gate: float, t0: float, t1: float, v: float,
              direction_sign: float) -> tuple[np.ndarray, float]:
    """Formation centre at the gate and course: y of the centre ~ 0 over [t0, t1], x = 0 at t_gate."""
    ts = np.arange(t0, t1 + 1e-9, FIT_DT_S)
    sn, se, _ = track.at(ts)
    A = np.stack([np.ones_like(ts), ts - t_gate], axis=1)
    (cn, vn), *_ = np.linalg.lstsq(A, sn, rcond=None)
    (ce, ve), *_ = np.linalg.lstsq(A, se, rcond=None)
    theta0 = float(np.arctan2(ve, vn))
    c0 = np.array([cn, ce])
    w_gate = np.sqrt(len(ts))

    def residual(p):
        c = c0 + p[:2]
        th = theta0 + p[2]
        pos = c + direction_sign * v * (ts - t_gate)[:, None] * unit(th)
        _, y = ship_frame(track, ts, pos[:, 0], pos[:, 1])
        xg, _ = ship_frame(track, np.array([t_gate]), np.array([c[0]]), np.array([c[1]]))
        return np.concatenate([y, w_gate * xg])

    sol = least_squares(residual, np.zeros(3), x_scale=np.array([1.0, 1.0, 0.01]), method="lm")
    return c0 + sol.x[:2], theta0 + float(sol.x[2])


def plan_pass(index: int, window: PassWindow, track: LocalTrack, spec: SurveySpec,
              formation: Formation, *, path=None) -> PassGeometry:
    s = spec.survey
    # ship speed on the leg from a straight fit over the pass window
    tw = np.arange(window.t_start, window.t_end + 1e-9, 1.0)
    sn, se, _ = track.at(tw)
    U = float(np.hypot(np.polyfit(tw, sn, 1)[0], np.polyfit(tw, se, 1)[0])) if len(tw) > 2 else window.leg.speed_mps
    v = pass_speed(spec, U, index=index, path=path)
    rel = closing_speed(spec, U, v)
    sign = -1.0 if s.direction == "reciprocal" else 1.0
    aft, fore = s.extent_m
    t_gate = window.t_gate
    t_est0, t_est1 = t_gate - fore / rel, t_gate - aft / rel
    centre, course = _fit_line(track, t_gate, t_est0, t_est1, v, sign)
    heading = course if sign > 0 else course + np.pi

    # invert x(t) lane by lane on a fine grid around the measurement
    pad = 5.0 + 0.1 * (t_est1 - t_est0)
    tf = np.arange(t_est0 - pad, t_est1 + pad + 1e-9, FINE_DT_S)
    c_t = centre + sign * v * (tf - t_gate)[:, None] * unit(course)
    xs = grid_x(s.extent_m, s.sample_spacing_m)
    y_nom = np.array(sorted(set(formation.y_m)))  # lanes by index order
    lanes = np.argsort(np.argsort(y_nom))
    g_lane, g_x, g_y, g_t = [], [], [], []
    lane_err = np.zeros(len(y_nom))
    t_first, t_last = np.inf, -np.inf
    for li, y_l in zip(lanes, y_nom):
        p = c_t + y_l * starboard(course)
        x, y = ship_frame(track, tf, p[:, 0], p[:, 1])
        if np.any(np.diff(x) >= 0):
            raise UserError(f"pass {index} at {window.requested_heading_deg:g}°: the ship's track does "
                            f"not pass the formation steadily (relative motion reverses)", path=path)
        tk = np.interp(xs, x[::-1], tf[::-1])
        yk = np.interp(tk, tf, y)
        inside = (tf >= tk.min()) & (tf <= tk.max())
        lane_err[li] = float(np.max(np.abs(y[inside] - y_l))) if inside.any() else 0.0
        t_first, t_last = min(t_first, tk.min()), max(t_last, tk.max())
        g_lane.append(np.full(len(xs), li))
        g_x.append(xs.copy())
        g_y.append(yk)
        g_t.append(tk)
    t_measure = t_first - MARGIN_S
    t_run_out = t_last + MARGIN_S
    t_run_in = t_measure - run_in_m(spec) / v
    t_end = t_run_out + s.run_out_m / v
    w = np.arange(t_measure, t_run_out + 1e-9, 1.0)
    h = np.radians(track.at(w)[2])
    ship_heading = float(np.mod(np.degrees(np.arctan2(np.sin(h).mean(), np.cos(h).mean())), 360.0))
    return PassGeometry(index=index, window=window, t_gate=t_gate, ship_heading_deg=ship_heading,
                        ship_speed_mps=U, centre_ne=centre, heading_rad=float(heading),
                        course_rad=float(course), speed_mps=v, t_run_in=t_run_in,
                        t_measure=t_measure, t_run_out=t_run_out, t_end=t_end,
                        grid_lane=np.concatenate(g_lane), grid_x=np.concatenate(g_x),
                        grid_y=np.concatenate(g_y), grid_t=np.concatenate(g_t),
                        lane_error_m=lane_err)
