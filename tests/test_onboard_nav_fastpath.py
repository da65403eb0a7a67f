"""The filter's fast paths (np.dot for `@`, the cached Q dt, the estimate from one tolist, the
agent's transponder placement without readings) give the plain formulas' numbers bit for bit."""

import math

import numpy as np

from fleetplan.nav.onboard import (B, CE, CN, E, K, KAPPA, N, NX, PSI, RHO, Controls, NavState,
                                   OnboardConfig, OnboardFilter, _scalar_update, ground_velocity,
                                   predict, update_range, wrap)
from fleetplan.vehicle_io import SensorReading


def _random_state(rng) -> NavState:
    a = rng.standard_normal((NX, NX))
    P = a @ a.T * rng.uniform(1e-4, 10.0)
    x = rng.standard_normal(NX)
    x[K], x[KAPPA] = 1.0 + 0.05 * x[K], 1.0 + 0.01 * x[KAPPA]
    return NavState(float(rng.uniform(0, 1000)), x, P)


def _plain_predict(state, dt, u, cfg):
    """eq. 5–8 written the obvious way: F built in full, `@`, Q dt formed every time."""
    n, e, psi, rho, k, cn, ce, b, kappa = state.x.tolist()
    dpsi = u.dpsi_gyro_rad + rho * dt
    psim = psi + 0.5 * dpsi
    c, s = math.cos(psim), math.sin(psim)
    uc = u.speed_mps * u.cos_pitch
    v = k * uc
    xn = np.array((n + dt * (v * c + cn), e + dt * (v * s + ce), wrap(psi + dpsi),
                   rho, k, cn, ce, b, kappa))
    F = np.eye(NX)
    hdt = 0.5 * dt * dt
    F[N, PSI], F[N, RHO], F[N, K], F[N, CN] = -dt * v * s, -hdt * v * s, dt * uc * c, dt
    F[E, PSI], F[E, RHO], F[E, K], F[E, CE] = dt * v * c, hdt * v * c, dt * uc * s, dt
    F[PSI, RHO] = dt
    Pn = F @ state.P @ F.T
    Pn += (cfg._q_gyro if u.has_gyro else cfg._q_free) * dt
    q = (k * cfg.speed_sigma_mps) ** 2 * cfg.speed_sample_s * dt
    Pn[N, N] += q * c * c
    Pn[E, E] += q * s * s
    Pn[N, E] = Pn[E, N] = Pn[N, E] + q * c * s
    return NavState(state.t + dt, xn, Pn)


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_predict_matches_the_plain_formula_bit_for_bit_whatever_the_interval():
    rng = np.random.default_rng(11)
    cfg = OnboardConfig()
    for i in range(400):
        st = _random_state(rng)
        # repeated intervals (served from the cache) and fresh ones
        dt = (0.25, 0.0304, float(rng.uniform(1e-4, 2.0)))[i % 3]
        u = Controls(float(rng.uniform(0, 2)), math.cos(rng.uniform(-0.3, 0.3)),
                     float(rng.normal(0, 0.05)), bool(i % 2))
        fast, plain = predict(st, dt, u, cfg), _plain_predict(st, dt, u, cfg)
        assert fast.t == plain.t
        assert _bits(fast.x) == _bits(plain.x)
        assert _bits(fast.P) == _bits(plain.P)


def test_the_cached_process_noise_is_never_written_into():
    cfg = OnboardConfig()
    st = _random_state(np.random.default_rng(3))
    u = Controls(1.5, 1.0, 0.01, True)
    first = predict(st, 0.25, u, cfg)
    for _ in range(5):
        st = predict(st, 0.25, u, cfg)
    assert _bits(predict(NavState(first.t - 0.25, first.x, first.P), 0.25, u, cfg).P) == \
        _bits(_plain_predict(NavState(first.t - 0.25, first.x, first.P), 0.25, u, cfg).P)
    assert _bits(cfg._qdt_gyro[0.25]) == _bits(cfg._q_gyro * 0.25)


def test_scalar_update_matches_the_plain_formula_bit_for_bit():
    rng = np.random.default_rng(5)
    for _ in range(300):
        st = _random_state(rng)
        h = np.zeros(NX)
        h[N], h[E], h[KAPPA] = rng.standard_normal(3)
        y, r = float(rng.normal()), float(rng.uniform(0.01, 2.0))
        ph = st.P @ h
        s = float(h @ ph) + r
        x = st.x + ph * (y / s)
        x[PSI] = wrap(x[PSI])
        P = st.P - (ph[:, None] * ph) * (1.0 / s)
        got = _scalar_update(st, h, y, r)
        assert _bits(got.x) == _bits(x) and _bits(got.P) == _bits(P)


def test_a_range_update_is_the_plain_one_bit_for_bit():
    rng = np.random.default_rng(8)
    cfg = OnboardConfig()
    for _ in range(200):
        st = _random_state(rng)
        st = NavState(st.t, st.x, st.P * 1e-3)      # a settled filter: the reply is taken
        u = Controls(1.5, 1.0, 0.0, True)
        beacon = (float(rng.uniform(-300, 300)), float(rng.uniform(-300, 300)), 20.0)
        vn, ve = ground_velocity(st, u)
        dn, de, dz = st.x[N] - beacon[0], st.x[E] - beacon[1], 10.0 - beacon[2]
        rng_m = math.sqrt(dn * dn + de * de + dz * dz) + float(rng.normal(0, 0.2))
        got, gate = update_range(st, rng_m, beacon, 10.0, u, cfg)
        if not gate.accepted:
            continue
        # the same prediction, then P @ h and h @ P h with `@`
        from fleetplan.nav.ranging import predict_round_trip
        pred = predict_round_trip(float(st.x[N]), float(st.x[E]), 10.0, vn, ve, *beacon,
                                  kappa=float(st.x[KAPPA]), sound_speed_mps=cfg.sound_speed_mps)
        h = np.array((pred.d_north, pred.d_east, 0, 0, 0, 0, 0, 0, pred.d_kappa), float)
        r = (cfg.range_sigma_m + cfg.range_sigma_frac * rng_m) ** 2
        ph = st.P @ h
        s = float(h @ ph) + r
        x = st.x + ph * ((rng_m - pred.range_m) / s)
        x[PSI] = wrap(x[PSI])
        assert _bits(got.x) == _bits(x)


def _started_filter() -> OnboardFilter:
    cfg = OnboardConfig(initial_north_m=10.0, initial_east_m=-5.0)
    f = OnboardFilter(cfg)
    f.process(SensorReading("imu", {"t": 0.0, "wy": 0.0, "wz": 0.01}))
    f.process(SensorReading("speed", {"t": 0.0, "speed_mps": 1.5}))
    f.process(SensorReading("compass", {"t": 0.0, "heading_deg": 40.0}))
    f.process(SensorReading("imu", {"t": 0.05, "wy": 0.0, "wz": 0.012}))
    f.process(SensorReading("compass", {"t": 0.25, "heading_deg": 40.3}))
    return f


def test_the_estimate_holds_the_states_own_numbers():
    f = _started_filter()
    est = f.estimate()
    st, u = f.state, f.controls()
    x = st.x
    vn, ve = ground_velocity(st, u)
    assert est.north_m == float(x[N]) and est.east_m == float(x[E])
    assert est.heading_deg == math.degrees(x[PSI]) % 360.0
    assert (est.vel_north_mps, est.vel_east_mps) == (vn, ve)
    assert est.speed_mps == math.hypot(vn, ve)
    assert est.water_speed_mps == float(x[K]) * u.speed_mps
    assert (est.current_north_mps, est.current_east_mps) == (float(x[CN]), float(x[CE]))
    assert est.north_std_m == math.sqrt(st.P[N, N]) and est.east_std_m == math.sqrt(st.P[E, E])
    assert est.heading_std_deg == math.degrees(math.sqrt(st.P[PSI, PSI]))
    assert est.compass_bias_deg == math.degrees(x[B]) and est.range_scale == float(x[KAPPA])
    assert est.speed_scale == float(x[K]) and est.fixed is True


def test_placing_beacons_is_processing_one_reading_each():
    placed, processed = _started_filter(), _started_filter()
    rows = [("bow", np.float64(50.25), np.float64(-3.5), 2.5, 1.2),
            ("stern", np.float64(10.0), np.float64(4.0), 3.0, 0.0)]
    for t in (0.4, 0.9):
        placed.place_beacons(t, rows)
        for tid, n, e, d, sig in rows:
            processed.process(SensorReading("beacons", {"t": t, "beacon": tid, "north_m": n,
                                                        "east_m": e, "depth_m": d, "sigma_m": sig}))
    assert placed.state.t == processed.state.t
    assert _bits(placed.state.P) == _bits(processed.state.P)
    for tid in ("bow", "stern"):
        a, b = placed._beacons[tid], processed._beacons[tid]
        assert (a.t, a.n, a.e, a.d, a.s) == (b.t, b.n, b.e, b.d, b.s)
        assert all(type(v) is float for v in a.n + a.e)
