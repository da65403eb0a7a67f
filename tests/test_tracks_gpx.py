"""GPX: tracks keep their own times; routes are sailed at the ship's speed."""

from __future__ import annotations

import re
from datetime import datetime, timezone

import numpy as np
import pytest
from pymap3d.lox import loxodrome_inverse

from fleetplan.errors import UserError
from fleetplan.tracks import read_track
from tests.tracks_helpers import TRACKS

VISNJAN = TRACKS / "gpxpy_around-visnjan-with-car.gpx"
ROUTE = """<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">
  <rte><name>range</name>
    <rtept lat="47.9800" lon="-116.5600"><name>A</name></rtept>
    <rtept lat="47.9845" lon="-116.5600"><name>B</name></rtept>
    <rtept lat="47.9845" lon="-116.5540"><name>C</name></rtept>
  </rte>
</gpx>
"""


def test_gpx_track_keeps_the_times_of_its_points():
    times = [datetime.fromisoformat(t.replace("Z", "+00:00"))
             for t in re.findall(r"<trkpt[^>]*>.*?<time>([^<]+)</time>", VISNJAN.read_text())]
    track = read_track(VISNJAN)
    assert track.epoch == times[0]
    np.testing.assert_allclose(track.t, [(t - times[0]).total_seconds() for t in times])
    assert track.route is None


def test_gpx_route_is_sailed_at_the_ship_speed(tmp_path):
    path = tmp_path / "route.gpx"
    path.write_text(ROUTE)
    speed = 2.5
    track = read_track(path, ship_speed_mps=speed)
    pts = [(47.98, -116.56), (47.9845, -116.56), (47.9845, -116.554)]
    legs = [loxodrome_inverse(*a, *b) for a, b in zip(pts[:-1], pts[1:])]
    length_m = sum(float(d) for d, _ in legs)
    assert track.t[-1] == pytest.approx(length_m / speed, abs=1e-6)
    assert [w.name for w in track.route] == ["A", "B", "C"]
    assert track.heading_source == "route"
    assert np.max(np.diff(track.t)) <= 2.0
    np.testing.assert_allclose(track.speed_mps, speed)
    first_leg = track.t < length_m / speed / 3
    np.testing.assert_allclose(track.heading_deg[first_leg], float(legs[0][1]) % 360, atol=1e-6)
    assert (track.lat[-1], track.lon[-1]) == pytest.approx(pts[-1], abs=1e-9)


def test_gpx_route_without_a_ship_speed_is_refused(tmp_path):
    path = tmp_path / "route.gpx"
    path.write_text(ROUTE)
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "--ship-speed" in err.value.message and err.value.path == str(path)


def test_gpx_that_is_not_xml_is_refused(tmp_path):
    path = tmp_path / "broken.gpx"
    path.write_text(ROUTE[:200])
    with pytest.raises(UserError) as err:
        read_track(path, ship_speed_mps=2.0)
    assert err.value.path == str(path)


def test_gpx_track_whose_points_share_one_dummy_time_is_read_as_a_route(tmp_path):
    pts = "".join(f'<trkpt lat="{47.98 + 0.001 * i}" lon="-116.56"><time>1901-12-13T20:45:52Z</time></trkpt>'
                  for i in range(5))
    path = tmp_path / "planned.gpx"
    path.write_text(f'<gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{pts}'
                    '</trkseg></trk></gpx>')
    with pytest.raises(UserError):
        read_track(path)  # no speed: as for any route
    track = read_track(path, ship_speed_mps=2.0)
    assert track.route is not None and len(track.route) == 5
    assert any("read as a route" in r for r in track.report)


def test_gpx_track_speeds_are_kept(tmp_path):
    pts = "".join(f'<trkpt lat="{47.98 + 0.0001 * i}" lon="-116.56"><time>2026-06-14T12:00:0{i}Z</time>'
                  f'<speed>{1.0 + i}</speed></trkpt>' for i in range(3))
    path = tmp_path / "speeds.gpx"
    path.write_text(f'<gpx version="1.0" xmlns="http://www.topografix.com/GPX/1/0"><trk><trkseg>{pts}'
                    '</trkseg></trk></gpx>')
    np.testing.assert_allclose(read_track(path).speed_mps, [1.0, 2.0, 3.0])


def test_gpx_route_leaves_at_the_start_time_given(tmp_path):
    path = tmp_path / "route.gpx"
    path.write_text(ROUTE)
    start = datetime(2026, 6, 14, 8, 30, tzinfo=timezone.utc)
    track = read_track(path, ship_speed_mps=2.0, start_utc=start)
    assert track.epoch == start
    assert not any("nominal" in r for r in track.report)
