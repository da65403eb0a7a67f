"""Finding passes: straight, steady legs at the requested headings, long enough for the pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.passes import find_passes, track_legs
from fleetplan.track import LocalTrack
from fleetplan.transit import Pose, advance, dubins

SPEED = 2.5


def leg_track(legs, turn_radius=120.0, dt=1.0):
    """A ship sailing straight legs [(pose, length)] joined by turns, at SPEED, sampled every dt."""
    pts = []
    for k, (p, L) in enumerate(legs):
        pts += [(p.n + s * math.cos(p.theta), p.e + s * math.sin(p.theta), p.theta)
                for s in np.arange(0, L, 0.5)]
        end = p.ahead(L)
        if k + 1 < len(legs):
            q = end
            for seg in dubins(end, legs[k + 1][0], turn_radius)[0]:
                pts += [(a.n, a.e, a.theta) for a in (advance(q, seg, s) for s in np.arange(0, seg.length, 0.5))]
                q = advance(q, seg, seg.length)
    arr = np.array(pts)
    s = np.concatenate([[0], np.cumsum(np.hypot(np.diff(arr[:, 0]), np.diff(arr[:, 1])))])
    t = np.arange(0, s[-1] / SPEED, dt)
    d = t * SPEED
    h = np.degrees(np.interp(d, s, np.unwrap(arr[:, 2]))) % 360
    return LocalTrack(t=t, north=np.interp(d, s, arr[:, 0]), east=np.interp(d, s, arr[:, 1]),
                      heading_deg=h, speed_mps=np.full_like(t, SPEED))


def cross(h_deg, half=300.0):
    th = math.radians(h_deg)
    return Pose(-half * math.cos(th), -half * math.sin(th), th), 2 * half


def need(_u):
    return (60.0, 40.0)


def test_one_pass_per_heading_in_time_order():
    track = leg_track([cross(0), cross(90), cross(180)])
    found = find_passes(track, [180, 0, 90], 10.0, need)
    assert [round(p.requested_heading_deg) for p in found] == [0, 90, 180]
    assert all(p.t_start < p.t_gate < p.t_end for p in found)
    assert all(a.t_end <= b.t_start for a, b in zip(found, found[1:]))


def test_gate_is_the_legs_closest_point_to_the_centre():
    track = leg_track([cross(0, half=400.0), cross(90)])
    centre = (-100.0, 0.0)           # on the north leg, 100 m south of its middle
    p = find_passes(track, [0], 10.0, need, centre_ne=centre)[0]
    n, e, _ = track.at(p.t_gate)
    assert math.hypot(n - centre[0], e - centre[1]) < SPEED * 1.0   # within one 1 s sample
    assert p.centre_miss_m < 1.5


def test_gate_is_the_legs_middle_without_a_centre():
    track = leg_track([cross(0), cross(90)])
    p = find_passes(track, [90], 10.0, need)[0]
    assert p.t_gate == pytest.approx(0.5 * (p.leg.t0 + p.leg.t1), abs=1.0)


def test_heading_never_held_names_the_headings_the_track_has():
    track = leg_track([cross(0), cross(90)])
    with pytest.raises(UserError) as exc:
        find_passes(track, [0, 45], 10.0, need)
    msg = str(exc.value)
    assert "no pass at heading 45°" in msg
    assert "0°" in msg and "90°" in msg


def test_leg_too_short_for_run_in_measure_and_run_out_is_refused():
    track = leg_track([cross(0, half=60.0), cross(90, half=60.0)])   # 48 s legs
    with pytest.raises(UserError) as exc:
        find_passes(track, [0], 10.0, lambda u: (60.0, 40.0))
    assert "too short" in str(exc.value) and "100 s" in str(exc.value)


def test_heading_tolerance_decides_what_counts_as_the_heading():
    track = leg_track([cross(7), cross(97)])
    assert find_passes(track, [0], 10.0, need)
    with pytest.raises(UserError):
        find_passes(track, [0], 5.0, need)


def test_turns_are_not_legs():
    track = leg_track([cross(0), cross(180)], turn_radius=80.0)
    legs = track_legs(track, 10.0)
    # two straight legs; the 180° turn between them (about 100 s at 2.5 m/s) holds no heading long
    assert sorted(round(l.heading_deg) % 360 for l in legs) == [0, 180]


@pytest.mark.parametrize("name", ["gpsd_ais-nmea.log", "gpsd_humminbird-M37.log", "gpsd_saab-r4.log",
                                  "gpxpy_around-visnjan-with-car.gpx", "rtz/Rtz10Mandatory.rtz"])
def test_real_tracks_without_a_ranging_pattern_end_in_the_no_pass_message(name):
    from fleetplan.planner import make_plan
    from fleetplan.spec import load_spec
    from fleetplan.tracks import read_track
    from tests.conftest import MISSIONS, shared_path

    path = shared_path("real-tracks", *name.split("/"))
    track = read_track(path, ship_speed_mps=5.0)
    with pytest.raises(UserError) as exc:
        make_plan(track, load_spec(MISSIONS / "bundled" / "survey.toml"), optimise=False)
    assert "no pass at heading 0°: the track holds legs at" in str(exc.value)
    assert exc.value.path == str(path)
