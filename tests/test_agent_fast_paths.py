"""The agent's fast paths (the ship fit's unwrap and one-time arc, the controllers' states built
without their dataclass __init__, limits written as conditionals) give the plain formulas'
numbers bit for bit."""

import math
import pickle

import numpy as np

from fleetplan.agent.agent import Agent, _arc, _unwrap
from fleetplan.agent.controllers import (DepthGains, DepthState, RpmFit, SpeedGains,
                                         SpeedState, _clamp, depth_control, frozen_instance,
                                         heading_control, speed_control)
from fleetplan.nav.onboard import initial_state
from fleetplan.vehicle_io import Actuators


def _same(a, b) -> bool:
    """The same doubles, bit for bit (NaN and signed zeros included)."""
    return np.asarray(a, float).tobytes() == np.asarray(b, float).tobytes()


def test_the_unwrap_of_a_ship_track_is_numpys_bit_for_bit():
    rng = np.random.default_rng(3)
    for i in range(3000):
        k = int(rng.integers(1, 12))
        step = (0.05, 1.0, 3.5)[i % 3]          # small turns, large ones, jumps past pi
        h = np.cumsum(rng.normal(0.0, step, k)) % (2 * math.pi) - math.pi * (i % 2)
        if i % 7 == 0:
            h[int(rng.integers(0, k))] = -0.0
        if i % 11 == 0:
            h[int(rng.integers(0, k))] = math.nan
        assert _same(_unwrap(h, h.tolist()), np.unwrap(h))


def test_the_arc_over_one_interval_is_the_array_formulas():
    rng = np.random.default_rng(4)
    for i in range(3000):
        h1 = float(rng.uniform(-4, 4))
        r = (0.0, 5e-7, float(rng.normal(0, 0.02)))[i % 3]
        dt = float(rng.uniform(-30, 30))
        fast = _arc(h1, r, dt)
        plain = _arc(h1, r, np.array([dt]))      # numpy's sines and cosines, on an array
        assert _same(fast[0], plain[0][0]) and _same(fast[1], plain[1][0])


def _plain_depth_control(gains, state, depth_ref_m, depth_m, pitch_rad, dt_s, pitch_ref_rad=0.0):
    e = depth_ref_m - depth_m
    p_term = _clamp(gains.kp_depth * e, gains.kp_pitch * gains.max_pitch_rad)
    integral = state.integral_m_s
    raw = p_term + gains.ki_depth * integral - gains.kp_pitch * (pitch_ref_rad - pitch_rad)
    out = _clamp(raw, gains.max_elevator_rad)
    if gains.ki_depth > 0 and not ((raw != out) and (e * raw > 0)) and abs(e) < gains.integral_band_m:
        integral = _clamp(integral + e * dt_s, gains.max_integral_rad / gains.ki_depth)
    return out, DepthState(integral)


def _plain_speed_control(fit, gains, state, speed_ref_mps, measured, dt_s):
    if measured is None or (gains.kp_trim == 0.0 and gains.ki_trim == 0.0):
        return fit.rpm(speed_ref_mps), state
    e = speed_ref_mps - measured
    integral = state.integral_m
    if gains.ki_trim > 0:
        integral = _clamp(integral + e * dt_s, gains.max_trim_mps / gains.ki_trim)
    trim = _clamp(gains.kp_trim * e + gains.ki_trim * integral, gains.max_trim_mps)
    return fit.rpm(speed_ref_mps + trim), SpeedState(integral)


def test_the_controllers_give_the_plain_formulas_commands_and_states():
    rng = np.random.default_rng(5)
    dg, sg, fit = DepthGains(), SpeedGains(kp_trim=0.3, ki_trim=0.02, max_trim_mps=0.3), RpmFit()
    ds, ss = DepthState(), SpeedState()
    pds, pss = DepthState(), SpeedState()
    for _ in range(5000):
        ref, depth = float(rng.uniform(0, 20)), float(rng.uniform(0, 20))
        if rng.random() < 0.5:
            depth = ref + float(rng.normal(0, 0.3))    # inside the integrator's band
        pitch, dt = float(rng.normal(0, 0.2)), float(rng.uniform(0.01, 1.0))
        (out, ds), (pout, pds) = (depth_control(dg, ds, ref, depth, pitch, dt),
                                  _plain_depth_control(dg, pds, ref, depth, pitch, dt))
        assert _same(out, pout) and ds == pds and _same(ds.integral_m_s, pds.integral_m_s)
        sref = float(rng.uniform(0, 2))
        measured = None if rng.random() < 0.1 else float(rng.uniform(0, 2))
        (rpm, ss), (prpm, pss) = (speed_control(fit, sg, ss, sref, measured, dt),
                                  _plain_speed_control(fit, sg, pss, sref, measured, dt))
        assert _same(rpm, prpm) and ss == pss


def test_a_frozen_value_built_fast_is_the_dataclasses_own():
    for cls, kw in ((DepthState, {"integral_m_s": 1.25}), (SpeedState, {"integral_m": -0.5}),
                    (Actuators, {"rpm": 800.0, "rudder_rad": -0.1, "elevator_rad": 0.05})):
        fast, plain = frozen_instance(cls, kw), cls(**kw)
        assert fast == plain and hash(fast) == hash(plain) and repr(fast) == repr(plain)
        assert pickle.loads(pickle.dumps(fast)) == plain
        assert pickle.dumps(fast) == pickle.dumps(plain)


def test_limits_as_conditionals_are_min_and_max_nan_and_signed_zeros_included():
    values = (-2.0, -1.0, -0.0, 0.0, 1e-3, 0.3, 1.0, 2.0, math.inf, -math.inf, math.nan)
    for a in values:
        for b in values:
            assert _same(b if b > a else a, max(a, b))
            assert _same(b if b < a else a, min(a, b))


class _Driver:
    def __init__(self):
        self.commands = []

    def command(self, a):
        self.commands.append(a)


class _Clock:
    def now(self):
        return 0.0


def _plain_control(ag, now):
    """Agent._control as first written (builtins min and max, Actuators(...))."""
    dt = ag._ctl_dt if ag._last_ctl_t is None else min(max(now - ag._last_ctl_t, 1e-3), 1.0)
    course_deg, speed_ref, depth_ref = ag._desired
    est = ag.estimate()
    cfg = ag.cfg
    heading_ref = math.radians(course_deg)
    water = est.water_speed_mps
    if cfg.current_compensation and speed_ref > 0.2:
        c_perp = -est.current_north_mps * math.sin(heading_ref) + est.current_east_mps * math.cos(heading_ref)
        s = max(-1.0, min(1.0, c_perp / max(speed_ref, 0.3)))
        heading_ref -= max(-math.radians(cfg.max_crab_deg), min(math.radians(cfg.max_crab_deg), math.asin(s)))
    lead = ag._delay_s
    heading = math.radians(est.heading_deg) + ag._yaw_rate * lead
    pitch = ag._pitch + ag._pitch_rate * lead
    depth = ag._depth_m - water * math.sin(ag._pitch) * lead
    rudder = heading_control(cfg.heading, heading_ref, heading, ag._yaw_rate)
    elevator, dstate = _plain_depth_control(cfg.depth, ag._dstate, depth_ref, depth, pitch, dt)
    measured = water if water > 0.05 else None
    rpm, sstate = _plain_speed_control(cfg.rpm_fit, cfg.speed, ag._sstate, speed_ref, measured, dt)
    return Actuators(rpm=rpm, rudder_rad=rudder, elevator_rad=elevator), math.degrees(heading_ref) % 360.0, \
        dstate, sstate


def test_the_agents_control_tick_is_the_plain_formulas():
    rng = np.random.default_rng(6)
    driver = _Driver()
    ag = Agent("auv1", None, driver, _Clock())
    now = 10.0
    for i in range(2000):
        st = initial_state(now, float(rng.uniform(-3, 3)), ag.filter.cfg)
        x = st.x.copy()
        x[5], x[6] = rng.normal(0, 0.4, 2)            # currents, some strong enough to clip the crab
        ag.filter.state = st._replace(x=x)
        ag.filter._speed = float(rng.uniform(0, 2))
        ag._desired = (float(rng.uniform(0, 360)), float((0.0, 0.25, 1.5)[i % 3] + rng.uniform(0, 0.5)),
                       float(rng.uniform(0, 20)))
        ag._yaw_rate, ag._pitch_rate = rng.normal(0, 0.05, 2).tolist()
        ag._pitch, ag._depth_m = float(rng.normal(0, 0.2)), float(rng.uniform(0, 20))
        now += (0.25, 1e-4, 3.0)[i % 3]            # the interval's limits too
        plain, cmd_deg, dstate, sstate = _plain_control(ag, now)
        ag._control(now)
        assert driver.commands[-1] == plain and _same(ag._heading_cmd, cmd_deg)
        assert ag._dstate == dstate and ag._sstate == sstate


def test_a_shared_window_of_ship_reports_is_fitted_once_with_the_same_numbers():
    from fleetplan.agent.agent import _FITS, ShipFit
    rng = np.random.default_rng(7)
    for i in range(200):
        k = int(rng.integers(1, 9))
        t0 = float(rng.uniform(0, 1000))
        rows = [(t0 + 5.0 * j, float(rng.normal(0, 300)), float(rng.normal(0, 300)),
                 float(rng.uniform(-math.pi, math.pi))) for j in range(k)]
        _FITS.clear()
        first = ShipFit._fit_rows(rows)
        again = ShipFit._fit_rows(list(rows))             # another agent, the same reports
        plain = ShipFit._fit_window(np.asarray(rows, float), rows)
        assert again is first and _same(first, plain)
    # a window differing only in a zero's sign is another window
    _FITS.clear()
    rows = [(0.0, 1.0, 2.0, 0.0), (5.0, 3.0, 4.0, 0.1), (10.0, 5.0, 6.0, 0.2)]
    signed = [(0.0, 1.0, 2.0, -0.0)] + rows[1:]
    assert ShipFit._fit_rows(rows) is not ShipFit._fit_rows(signed)
    assert _same(ShipFit._fit_rows(signed), ShipFit._fit_window(np.asarray(signed, float), signed))
