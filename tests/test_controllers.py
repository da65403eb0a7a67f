"""The paper's controllers (eq. 1, eq. 2, Fig. 3, speed to RPM) on simple plants.

Plants: pitch as a damped second-order system driven by the elevator (elevator > 0 pitches the
nose down) with dz/dt = -u sin(theta); yaw as a first-order Nomoto model (rudder > 0 turns to
starboard). Coefficients of a ~2 m AUV at 1.5 m/s.
"""

import math

import pytest

from fleetplan.agent.controllers import (DepthGains, DepthState, HeadingGains, RpmFit, SpeedGains,
                                         SpeedState, depth_control, heading_control,
                                         lookahead_heading, speed_control)

DT = 0.05


def fly_depth(gains, z_ref, seconds, *, z0=0.0, pitch_moment=0.0, u=1.5):
    z, theta, q = z0, 0.0, 0.0
    state = DepthState()
    zs, elevators = [], []
    for _ in range(int(seconds / DT)):
        el, state = depth_control(gains, state, z_ref, z, theta, DT)
        q += (-3.0 * el - 2.0 * q - 0.5 * theta + pitch_moment) * DT
        theta += q * DT
        z += -u * math.sin(theta) * DT
        zs.append(z)
        elevators.append(el)
    return zs, elevators, state


def fly_heading(gains, ref_rad, seconds, psi0=0.0):
    psi, r = psi0, 0.0
    out = []
    for _ in range(int(seconds / DT)):
        rudder = heading_control(gains, ref_rad, psi, r)
        r += (0.5 * 1.5 * rudder - r) / 1.0 * DT
        psi += r * DT
        out.append((psi, rudder))
    return out


def test_depth_step_settles_within_10cm_without_overshooting_more_than_15cm():
    zs, _, _ = fly_depth(DepthGains(), 3.0, 60.0)
    settled_from = next(i for i in range(len(zs)) if all(abs(z - 3.0) < 0.1 for z in zs[i:]))
    assert settled_from * DT < 20.0
    assert max(zs) < 3.15


def test_depth_step_upward_settles_too():
    zs, _, _ = fly_depth(DepthGains(), 1.0, 60.0, z0=5.0)
    assert abs(zs[-1] - 1.0) < 0.1
    assert min(zs) > 1.0 - 0.15


def test_depth_integrator_removes_steady_error_from_a_pitch_trim_moment():
    # a buoyancy/trim moment the P terms alone would leave as a depth offset
    zs_p, _, _ = fly_depth(DepthGains(ki_depth=0.0), 3.0, 300.0, pitch_moment=0.05)
    zs_pi, _, _ = fly_depth(DepthGains(), 3.0, 300.0, pitch_moment=0.05)
    assert abs(zs_p[-1] - 3.0) > 0.04
    assert abs(zs_pi[-1] - 3.0) < 0.01


def test_elevator_saturates_and_the_integrator_does_not_wind_up_on_a_large_step():
    gains = DepthGains()
    zs, elevators, state = fly_depth(gains, 20.0, 10.0)
    assert max(abs(e) for e in elevators) <= gains.max_elevator_rad + 1e-12
    assert state.integral_m_s == 0.0          # far from the reference: nothing integrated
    zs, _, _ = fly_depth(gains, 20.0, 200.0)
    assert max(zs) < 20.3


def test_elevator_sign_dives_when_too_shallow():
    el, _ = depth_control(DepthGains(), DepthState(), 5.0, 2.0, 0.0, DT)
    assert el > 0  # nose down: the vehicle dives (vehicle_io convention)


def test_heading_step_turns_to_starboard_and_settles():
    out = fly_heading(HeadingGains(), math.radians(90.0), 40.0)
    assert out[0][1] > 0  # first rudder to starboard
    final = math.degrees(out[-1][0])
    assert abs(final - 90.0) < 0.5
    assert max(math.degrees(p) for p, _ in out) < 95.0


def test_heading_error_wraps_to_turn_the_short_way():
    rudder = heading_control(HeadingGains(), math.radians(350.0), math.radians(10.0))
    assert rudder < 0  # 20 deg to port, not 340 deg to starboard


def test_rudder_saturates():
    g = HeadingGains()
    assert heading_control(g, math.radians(179.0), 0.0) == pytest.approx(g.max_rudder_rad)


def test_lookahead_aims_at_the_point_lookahead_beyond_the_closest_point():
    # path due north from (0,0) to (100,0); vehicle 4 m to port (west) at north 20
    la = lookahead_heading(20.0, -4.0, (0.0, 0.0), (100.0, 0.0), 8.0)
    assert la.cross_track_m == pytest.approx(-4.0)
    assert la.along_track_m == pytest.approx(20.0)
    assert math.degrees(la.heading_rad) == pytest.approx(math.degrees(math.atan2(4.0, 8.0)))


def test_lookahead_on_the_path_follows_the_path():
    la = lookahead_heading(-10.0, 10.0, (0.0, 0.0), (-50.0, 50.0), 8.0)  # on a 135 deg leg
    assert math.degrees(la.heading_rad) % 360 == pytest.approx(135.0)
    assert la.cross_track_m == pytest.approx(0.0, abs=1e-9)


def test_lookahead_past_the_end_keeps_the_path_direction():
    la = lookahead_heading(101.0, 0.5, (0.0, 0.0), (100.0, 0.0), 8.0)
    assert la.along_track_m == pytest.approx(100.0)
    assert abs(math.degrees(la.heading_rad)) < 10.0


def test_lookahead_converges_onto_the_path_with_the_heading_controller():
    n, e, psi, r = 0.0, 10.0, 0.0, 0.0
    for _ in range(int(120 / DT)):
        la = lookahead_heading(n, e, (0.0, 0.0), (500.0, 0.0), 8.0)
        rudder = heading_control(HeadingGains(), la.heading_rad, psi, r)
        r += (0.75 * rudder - r) * DT
        psi += r * DT
        n += 1.5 * math.cos(psi) * DT
        e += 1.5 * math.sin(psi) * DT
    assert abs(e) < 0.2


def test_rpm_is_the_inverse_of_the_linear_fit():
    fit = RpmFit(slope_mps_per_rpm=0.001, offset_mps=0.1)
    assert fit.speed(fit.rpm(1.6)) == pytest.approx(1.6)
    assert fit.rpm(0.0) == 0.0
    assert fit.rpm(50.0) == fit.max_rpm


def test_speed_trim_raises_rpm_when_the_vehicle_is_slow_and_stays_bounded():
    fit = RpmFit()
    gains = SpeedGains(kp_trim=0.5, ki_trim=0.05, max_trim_mps=0.3)
    state = SpeedState()
    for _ in range(2000):
        rpm, state = speed_control(fit, gains, state, 1.5, 1.2, 0.25)
    assert rpm > fit.rpm(1.5)
    assert rpm <= fit.rpm(1.5 + 0.3) + 1e-9
    rpm_open, _ = speed_control(fit, SpeedGains(), SpeedState(), 1.5, 1.2, 0.25)
    assert rpm_open == pytest.approx(fit.rpm(1.5))


def _cross_track_after(seconds, crab):
    from fleetplan.agent.controllers import crab_corrected
    n, e, psi, r = 0.0, 3.0, 0.0, 0.0
    current_e = 0.2                       # across a path that runs due north
    for _ in range(int(seconds / DT)):
        la = lookahead_heading(n, e, (0.0, 0.0), (5000.0, 0.0), 8.0)
        vn, ve = 1.5 * math.cos(psi), 1.5 * math.sin(psi) + current_e
        ref = crab_corrected(la.heading_rad, psi, vn, ve) if crab else la.heading_rad
        rudder = heading_control(HeadingGains(), ref, psi, r)
        r += (0.75 * rudder - r) * DT
        psi += r * DT
        n += vn * DT
        e += ve * DT
    return la.cross_track_m


def test_crab_correction_removes_the_cross_current_offset_of_pure_lookahead():
    plain = _cross_track_after(200.0, crab=False)
    corrected = _cross_track_after(200.0, crab=True)
    assert abs(plain) > 0.5                 # ~ lookahead * c / u = 1.1 m
    assert abs(corrected) < 0.05
