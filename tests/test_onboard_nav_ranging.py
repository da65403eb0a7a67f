"""The round-trip range model: mean of the outbound and return slant legs, times the sound-speed scale."""

import math

import pytest

from fleetplan.nav.ranging import predict_round_trip, trilaterate


def test_a_moving_vehicle_ranges_the_mean_of_its_two_legs():
    # vehicle at 2 m/s heading straight away from a transponder 100 m north, 10 m below
    c = 1480.0
    t_send_pos = (0.0, 0.0, 0.0)
    beacon = (100.0, 0.0, 10.0)
    d_out = math.dist(t_send_pos, beacon)
    t_reply = d_out / c
    t_recv = t_reply
    for _ in range(5):
        t_recv = t_reply + math.dist((-2.0 * t_recv, 0.0, 0.0), beacon) / c
    recv_pos = (-2.0 * t_recv, 0.0, 0.0)
    d_back = math.dist(recv_pos, beacon)
    reported = 0.5 * (d_out + d_back)
    pred = predict_round_trip(*recv_pos, -2.0, 0.0, *beacon, kappa=1.0, sound_speed_mps=c)
    assert pred.range_m == pytest.approx(reported, abs=1e-3)   # a millimetre
    static = math.dist(recv_pos, beacon)
    assert abs(static - reported) > 0.1          # what ignoring the motion would cost


def test_sound_speed_scale_multiplies_the_range():
    a = predict_round_trip(0.0, 0.0, 3.0, 0.0, 0.0, 40.0, 30.0, 15.0, kappa=1.0)
    b = predict_round_trip(0.0, 0.0, 3.0, 0.0, 0.0, 40.0, 30.0, 15.0, kappa=1.01)
    assert b.range_m == pytest.approx(1.01 * a.range_m)
    assert a.range_m == pytest.approx(math.sqrt(40 ** 2 + 30 ** 2 + 12 ** 2))


def test_trilateration_recovers_the_position_from_slant_ranges():
    beacons = [(30.0, -50.0, 15.0), (30.0, 90.0, 15.0), (-110.0, 90.0, 15.0), (-110.0, -50.0, 15.0)]
    p = (-20.0, 10.0, 3.0)
    fix = trilaterate([(math.dist(p, b), *b) for b in beacons], depth_m=3.0)
    assert fix is not None
    assert fix[0] == pytest.approx(-20.0, abs=1e-3) and fix[1] == pytest.approx(10.0, abs=1e-3)


def test_trilateration_refuses_two_transponders():
    assert trilaterate([(50.0, 0.0, 0.0, 15.0), (60.0, 10.0, 0.0, 15.0)], depth_m=3.0) is None
