"""Every real track file in tests/data/tracks reads into a sane timed trajectory."""

from __future__ import annotations

import re

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.tracks import read_track
from tests.conftest import shared_path
from tests.tracks_helpers import TRACKS

GOOD = ["gpsd_saab-r4.log", "gpsd_humminbird-M37.log", "gpsd_ais-nmea.log",
        "gpxpy_around-visnjan-with-car.gpx", "rtz/RTZ1.1AllOptionalElementsAndAttributes.rtz"]


@pytest.mark.parametrize("name", GOOD)
def test_real_file_reads_into_a_strictly_timed_trajectory(name):
    track = read_track(TRACKS / name)
    assert len(track) >= 2
    assert np.all(np.diff(track.t) > 0)
    assert track.t[0] == 0.0
    assert np.all(np.abs(track.lat) <= 90) and np.all(np.abs(track.lon) <= 180)
    assert np.all((track.heading_deg >= 0) & (track.heading_deg < 360))
    assert np.all(np.isfinite(track.speed_mps)) and np.all(track.speed_mps >= 0)
    assert track.epoch.utcoffset().total_seconds() == 0
    assert track.source.endswith(name.split("/")[-1])


def test_rtz10_without_schedule_reads_with_a_ship_speed():
    track = read_track(TRACKS / "rtz/Rtz10Mandatory.rtz", ship_speed_mps=7.0)
    assert track.route is not None and len(track.route) == 6
    assert np.all(np.diff(track.t) > 0)


@pytest.mark.parametrize("name,date_field", [
    ("gpsd_saab-r4.log", r"\$GPRMC,[^,]*,A,[^,]*,[NS],[^,]*,[EW],[^,]*,[^,]*,(\d{6})"),
    ("gpsd_humminbird-M37.log", r"\$INRMC,[^,]*,A,[^,]*,[NS],[^,]*,[EW],[^,]*,[^,]*,(\d{6})"),
    ("gpsd_ais-nmea.log", r"\$GPRMC,[^,]*,A,[^,]*,[NS],[^,]*,[EW],[^,]*,[^,]*,(\d{6})"),
])
def test_nmea_epoch_takes_its_date_from_the_rmc_sentences(name, date_field):
    ddmmyy = re.search(date_field, (TRACKS / name).read_text()).group(1)
    track = read_track(TRACKS / name)
    assert track.epoch.strftime("%d%m%y") == ddmmyy


@pytest.mark.parametrize("name", [*GOOD, "rtz/Rtz10Mandatory.rtz", "rtz/DuplicateWaypointIdError.rtz"])
def test_copied_test_data_matches_the_shared_originals(name):
    original = shared_path("real-tracks", name)
    assert (TRACKS / name).read_bytes() == original.read_bytes()


def test_duplicate_waypoint_ids_are_refused_naming_file_and_id():
    path = TRACKS / "rtz/DuplicateWaypointIdError.rtz"
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "DuplicateWaypointIdError.rtz" in str(err.value)
    assert "duplicate waypoint id '11'" in str(err.value)
    second = [n for n, line in enumerate(path.read_text().splitlines(), 1) if 'id="11"' in line][1]
    assert err.value.line == second
