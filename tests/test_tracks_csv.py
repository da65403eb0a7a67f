"""CSV ship tracks: columns, times, heading sources."""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.tracks import detect_format, read_track

EAST_1S = [(f"2026-06-14T12:00:{s:02d}Z", 50.0, -1.0 + s * 3.0e-5) for s in range(6)]  # ~2.1 m/s east


def _write(tmp_path, header, rows, name="ship.csv", comment="# ship track\n"):
    path = tmp_path / name
    path.write_text(comment + header + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


def test_csv_with_heading_and_speed_columns_keeps_them(tmp_path):
    rows = [(t, lat, lon, 88.5, 2.0, "extra") for t, lat, lon in EAST_1S]
    track = read_track(_write(tmp_path, "t,lat,lon,heading_deg,speed_mps,note", rows))
    assert track.heading_source == "file"
    np.testing.assert_allclose(track.heading_deg, 88.5)
    np.testing.assert_allclose(track.speed_mps, 2.0)
    np.testing.assert_allclose(track.t, np.arange(6.0))
    assert track.epoch == datetime(2026, 6, 14, 12, 0, 0, tzinfo=timezone.utc)


def test_csv_without_heading_takes_the_direction_of_travel(tmp_path):
    track = read_track(_write(tmp_path, "time,lat,lon", EAST_1S))
    assert track.heading_source == "travel"
    np.testing.assert_allclose(track.heading_deg, 90.0, atol=0.01)
    metres_per_step = np.radians(3.0e-5) * 6.371e6 * np.cos(np.radians(50.0))  # sphere: within 0.5 %
    np.testing.assert_allclose(track.speed_mps, metres_per_step, rtol=0.01)


def test_csv_times_with_offsets_are_converted_to_utc(tmp_path):
    rows = [("2026-06-14T14:00:00+02:00", 50.0, -1.0), ("2026-06-14T12:00:10", 50.0001, -1.0)]
    track = read_track(_write(tmp_path, "t,lat,lon", rows))
    assert track.epoch == datetime(2026, 6, 14, 12, 0, 0, tzinfo=timezone.utc)
    np.testing.assert_allclose(track.t, [0.0, 10.0])


def test_csv_is_recognised_by_content_whatever_its_extension(tmp_path):
    path = _write(tmp_path, "t,lat,lon", EAST_1S, name="ship.nmea")
    assert detect_format(path) == "csv"
    assert len(read_track(path)) == len(EAST_1S)


def test_csv_time_going_backwards_is_refused_with_its_line(tmp_path):
    rows = list(EAST_1S)
    rows[3], rows[4] = rows[4], rows[3]
    path = _write(tmp_path, "t,lat,lon", rows)
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "backwards" in err.value.message
    assert err.value.line == 2 + 1 + 4  # comment, header, then the fifth row
    assert err.value.path == str(path)


@pytest.mark.parametrize("lat,lon,word", [("nan", -1.0, "number"), (91.0, -1.0, "latitude"),
                                          (50.0, 180.5, "longitude"), (-90.5, 0.0, "latitude")])
def test_csv_bad_coordinates_are_refused_with_their_line(tmp_path, lat, lon, word):
    rows = list(EAST_1S)
    rows[2] = (rows[2][0], lat, lon)
    with pytest.raises(UserError) as err:
        read_track(_write(tmp_path, "t,lat,lon", rows))
    assert err.value.line == 2 + 1 + 2 and word in err.value.message


def test_csv_header_without_rows_is_refused(tmp_path):
    with pytest.raises(UserError) as err:
        read_track(_write(tmp_path, "t,lat,lon", []))
    assert "no data rows" in err.value.message and err.value.line == 2


def test_csv_without_a_time_column_is_refused_at_its_header(tmp_path):
    with pytest.raises(UserError) as err:
        read_track(_write(tmp_path, "lat,lon", [(50.0, -1.0), (50.1, -1.0)]))
    assert "'t' or 'time'" in err.value.message and err.value.line == 2


def test_csv_unparseable_time_is_refused_with_its_line(tmp_path):
    rows = list(EAST_1S)
    rows[1] = ("yesterday", 50.0, -1.0)
    with pytest.raises(UserError) as err:
        read_track(_write(tmp_path, "t,lat,lon", rows))
    assert "ISO 8601" in err.value.message and err.value.line == 4


def test_direction_of_travel_is_steady_despite_metre_scale_fix_noise(tmp_path):
    rng = np.random.default_rng(3)
    n = 120
    east_m = 3.0 * np.arange(n) + rng.normal(0, 1.5, n)     # 3 m/s due east, 1.5 m fix noise
    north_m = rng.normal(0, 1.5, n)
    lat = 50.0 + north_m / 111_250.0
    lon = -1.0 + east_m / (111_320.0 * np.cos(np.radians(50.0)))
    rows = [(f"2026-06-14T12:{s // 60:02d}:{s % 60:02d}Z", f"{a:.8f}", f"{b:.8f}") for s, a, b in zip(range(n), lat, lon)]
    track = read_track(_write(tmp_path, "t,lat,lon", rows))
    err = (track.heading_deg[5:-5] - 90.0 + 180.0) % 360.0 - 180.0
    assert np.abs(err).max() < 10.0        # 1 s differences of the raw fixes swing by tens of degrees
    np.testing.assert_allclose(np.median(track.speed_mps), 3.0, rtol=0.05)
