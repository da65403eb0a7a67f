"""The paper's low-level controllers (section III.B): depth by eq. 1, heading by eq. 2 with the
look-ahead of Fig. 3, and speed to propeller RPM.

Pure functions of (gains, state, measurements) returning (command, new state): the state of a
controller (its integrator) is a small frozen value passed back in, so the agent can be
replayed and tested step by step.

Signs follow `fleetplan.vehicle_io`: depth positive down; pitch positive nose up; elevator > 0
pitches the nose down (the vehicle dives); rudder > 0 turns to starboard (heading increases).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

TWO_PI = 2.0 * math.pi


def _clamp(v: float, lim: float) -> float:
    return lim if v > lim else -lim if v < -lim else v


def frozen_instance(cls, fields: dict):
    """cls(**fields) for a frozen dataclass of plain fields, without its __init__ setting each
    through object.__setattr__ (a controller's new state at every control tick)."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def wrap_pi(a: float) -> float:
    return math.remainder(a, TWO_PI)


# -- depth: eq. 1 -------------------------------------------------------------------------------
@dataclass(frozen=True)
class DepthGains:
    """eq. 1's constants, in this module's signs (see `depth_control`)."""

    kp_depth: float = 0.3           # P_z, rad of elevator per m of depth error
    ki_depth: float = 0.01          # I_z, rad per m s
    kp_pitch: float = 0.9           # P_theta, rad of elevator per rad of pitch error
    max_elevator_rad: float = math.radians(20.0)
    max_pitch_rad: float = math.radians(20.0)   # limit on the pitch the depth loop asks for
    max_integral_rad: float = math.radians(8.0) # anti-windup: the integrator's share of elevator
    integral_band_m: float = 0.5    # anti-windup: integrate only this close to the reference


@dataclass(frozen=True)
class DepthState:
    integral_m_s: float = 0.0


def depth_control(gains: DepthGains, state: DepthState, depth_ref_m: float, depth_m: float,
                  pitch_rad: float, dt_s: float, pitch_ref_rad: float = 0.0
                  ) -> tuple[float, DepthState]:
    """Elevator (rad) from eq. 1: PI on depth error plus P on pitch error.

    As printed, eq. 1 adds P_theta (theta_ref - theta): with elevator > 0 pitching the nose
    down that term would push the pitch further from its reference (positive feedback). With
    these conventions the pitch term is subtracted, delta_E = P_z e_z + I_z int e_z
    - P_theta (theta_ref - theta); the paper's (positive) P_z, I_z, P_theta map one to one onto
    kp_depth, ki_depth, kp_pitch. With theta_ref = 0 the pitch term is depth-rate damping
    (dz/dt = -u sin(theta)), which is why the loop needs no derivative on depth. The depth
    terms are limited to `max_pitch_rad` of equivalent pitch demand, so a large step dives at a
    bounded pitch angle instead of saturating the elevator against the pitch term.
    Anti-windup: the integrator runs only within `integral_band_m` of the reference (it is
    there for trim, buoyancy and pitch-sensor offsets, not for the approach), stops while the
    elevator is saturated in the direction the error would drive it, and its contribution is
    clamped to `max_integral_rad`.
    """
    e = depth_ref_m - depth_m
    p_term = gains.kp_depth * e
    kp_pitch = gains.kp_pitch
    lim = kp_pitch * gains.max_pitch_rad
    p_term = lim if p_term > lim else -lim if p_term < -lim else p_term        # _clamp, inline
    integral = state.integral_m_s
    ki = gains.ki_depth
    i_term = ki * integral
    raw = p_term + i_term - kp_pitch * (pitch_ref_rad - pitch_rad)   # eq. 1
    lim = gains.max_elevator_rad
    out = lim if raw > lim else -lim if raw < -lim else raw
    saturated_same_way = (raw != out) and (e * raw > 0)
    if ki > 0 and not saturated_same_way and abs(e) < gains.integral_band_m:
        integral += e * dt_s
        cap = gains.max_integral_rad / ki
        integral = cap if integral > cap else -cap if integral < -cap else integral
    return out, frozen_instance(DepthState, {"integral_m_s": integral})


# -- heading: eq. 2 and Fig. 3 -----------------------------------------------------------------
@dataclass(frozen=True)
class HeadingGains:
    kp_heading: float = 0.8          # P_psi, rad of rudder per rad of heading error
    kd_rate: float = 0.0             # optional yaw-rate damping (rad per rad/s); eq. 2 has none
    max_rudder_rad: float = math.radians(25.0)


def heading_control(gains: HeadingGains, heading_ref_rad: float, heading_rad: float,
                    yaw_rate_rps: float = 0.0) -> float:
    """Rudder (rad) by eq. 2, the heading error wrapped to [-pi, pi) so it turns the short way."""
    raw = gains.kp_heading * wrap_pi(heading_ref_rad - heading_rad) - gains.kd_rate * yaw_rate_rps
    return _clamp(raw, gains.max_rudder_rad)   # eq. 2


class LookAhead(NamedTuple):
    heading_rad: float         # recommended heading, clockwise from north
    cross_track_m: float       # signed: > 0 when the vehicle is to starboard of the path
    along_track_m: float       # of the closest point, from the segment's start
    segment_length_m: float


def lookahead_heading(north_m: float, east_m: float, start: tuple[float, float],
                      end: tuple[float, float], lookahead_m: float) -> LookAhead:
    """Fig. 3: head for the point `lookahead_m` beyond the closest point on the segment.

    The closest point is clamped to the segment; the aim point may lie past its end, on the
    segment's extension, so the heading stays parallel to the path as the vehicle nears the
    waypoint (the helm moves to the next segment before then).
    """
    sn, se = start
    dn, de = end[0] - sn, end[1] - se
    length = math.hypot(dn, de)
    if length < 1e-9:
        return LookAhead(math.atan2(end[1] - east_m, end[0] - north_m), 0.0, 0.0, 0.0)
    un, ue = dn / length, de / length
    rn, re = north_m - sn, east_m - se
    along = rn * un + re * ue
    cross = -rn * ue + re * un          # starboard of a path heading (un, ue) is (-ue, un)
    along_c = min(max(along, 0.0), length)
    aim = along_c + lookahead_m
    an, ae = sn + aim * un, se + aim * ue
    return LookAhead(math.atan2(ae - east_m, an - north_m), cross, along_c, length)


def crab_corrected(heading_ref_rad: float, heading_rad: float, vel_north_mps: float,
                   vel_east_mps: float, max_crab_rad: float = math.radians(30.0)) -> float:
    """The heading that makes the *track over ground* point along `heading_ref_rad`.

    Fig. 3 aims the vehicle's heading at the look-ahead point; with a cross current the
    vehicle then crabs and settles off the path by about lookahead * c / u. Adding the crab
    angle (heading minus course over ground, from the navigation's velocity) removes that offset.
    """
    if vel_north_mps * vel_north_mps + vel_east_mps * vel_east_mps < 0.04:
        return heading_ref_rad   # too slow for a meaningful course over ground
    crab = wrap_pi(heading_rad - math.atan2(vel_east_mps, vel_north_mps))
    return heading_ref_rad + _clamp(crab, max_crab_rad)


# -- speed: inverse of the RPM fit, optional PI trim ------------------------------------------
@dataclass(frozen=True)
class RpmFit:
    """The vehicle's linear fit speed = slope * rpm + offset (section III.C, eq. 20)."""

    slope_mps_per_rpm: float = 1.5 / 1200.0
    offset_mps: float = 0.0
    max_rpm: float = 2000.0

    def speed(self, rpm: float) -> float:
        return self.slope_mps_per_rpm * rpm + self.offset_mps

    def rpm(self, speed_mps: float) -> float:
        if speed_mps <= 0.0:
            return 0.0
        return min(max((speed_mps - self.offset_mps) / self.slope_mps_per_rpm, 0.0), self.max_rpm)


@dataclass(frozen=True)
class SpeedGains:
    kp_trim: float = 0.0             # rpm-equivalent speed per m/s of speed error (0: open loop)
    ki_trim: float = 0.0             # per m of integrated speed error
    max_trim_mps: float = 0.3


@dataclass(frozen=True)
class SpeedState:
    integral_m: float = 0.0


def speed_control(fit: RpmFit, gains: SpeedGains, state: SpeedState, speed_ref_mps: float,
                  speed_measured_mps: float | None, dt_s: float) -> tuple[float, SpeedState]:
    """RPM for a speed: the fit inverted, trimmed by PI on the measured (e.g. navigated) speed."""
    if speed_measured_mps is None or (gains.kp_trim == 0.0 and gains.ki_trim == 0.0):
        return fit.rpm(speed_ref_mps), state
    e = speed_ref_mps - speed_measured_mps
    integral = state.integral_m
    ki, max_trim = gains.ki_trim, gains.max_trim_mps
    if ki > 0:
        integral = _clamp(integral + e * dt_s, max_trim / ki)
    trim = _clamp(gains.kp_trim * e + ki * integral, max_trim)
    return fit.rpm(speed_ref_mps + trim), frozen_instance(SpeedState, {"integral_m": integral})
