"""Files that are not ship tracks are refused with one message naming the file."""

from __future__ import annotations

import pytest

from fleetplan.errors import UserError
from fleetplan.tracks import read_track


def test_missing_file_is_refused(tmp_path):
    path = tmp_path / "nowhere.csv"
    with pytest.raises(UserError) as err:
        read_track(path)
    assert err.value.path == str(path) and "no such file" in err.value.message


def test_empty_file_is_refused(tmp_path):
    path = tmp_path / "empty.nmea"
    path.write_text("\n  \n")
    with pytest.raises(UserError) as err:
        read_track(path)
    assert err.value.path == str(path) and "empty" in err.value.message


def test_binary_file_is_refused(tmp_path):
    path = tmp_path / "track.csv"
    path.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(UserError) as err:
        read_track(path)
    assert err.value.path == str(path) and "binary" in err.value.message


def test_directory_is_refused(tmp_path):
    with pytest.raises(UserError) as err:
        read_track(tmp_path)
    assert err.value.path == str(tmp_path)


def test_xml_that_is_neither_gpx_nor_rtz_is_refused(tmp_path):
    path = tmp_path / "track.xml"
    path.write_text('<?xml version="1.0"?>\n<!-- a comment -->\n<kml><Document/></kml>\n')
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "<kml>" in err.value.message


def test_comments_only_nmea_log_has_no_usable_fixes(tmp_path):
    path = tmp_path / "quiet.nmea"
    path.write_text("# nothing but a header\n$GPGSA,A,3,11,32,14,28,22,03,10,08,17,,,,2.02,1.03,1.74*00\n")
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "no usable fixes" in err.value.message


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan")])
def test_impossible_ship_speed_is_refused(tmp_path, speed):
    path = tmp_path / "route.gpx"
    path.write_text('<gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><rte>'
                    '<rtept lat="1" lon="1"/><rtept lat="1.01" lon="1"/></rte></gpx>')
    with pytest.raises(UserError) as err:
        read_track(path, ship_speed_mps=speed)
    assert "ship speed" in err.value.message


def test_text_that_is_no_track_format_is_refused_naming_the_formats(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("# field notes\nthe ship left at noon\n")
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "not a ship track" in err.value.message and err.value.line == 2
