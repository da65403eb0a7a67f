"""RTZ routes: schedules, leg speeds and geometry, the date line, invalid routes."""

from __future__ import annotations

import re
from datetime import datetime

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.track import RouteWaypoint
from fleetplan.tracks import read_track
from fleetplan.tracks.route import leg_inverse
from tests.tracks_helpers import TRACKS

ALL_OPTIONAL = TRACKS / "rtz/RTZ1.1AllOptionalElementsAndAttributes.rtz"
MANDATORY_10 = TRACKS / "rtz/Rtz10Mandatory.rtz"
KNOT = 1852.0 / 3600.0


def _utc(text: str) -> datetime:
    return datetime.fromisoformat(text.rstrip("zZ") + "+00:00")


def _calculated_etas(text: str) -> list[datetime]:
    block = re.search(r"<calculated>(.*?)</calculated>", text, re.S).group(1)
    return [_utc(t) for t in re.findall(r'(?:eta|etd)="([^"]+)"', block)]


def _waypoints(text: str) -> list[RouteWaypoint]:
    return [RouteWaypoint(lat=float(a), lon=float(b)) for a, b in
            re.findall(r'<position lat="([^"]+)"\s+lon="([^"]+)"', text)]


def _track_time_at(track, wp) -> float:
    """When the track is at a waypoint (the resampled track holds each waypoint exactly)."""
    i = int(np.argmin(np.hypot(track.lat - wp.lat, (track.lon - wp.lon) * np.cos(np.radians(wp.lat)))))
    assert abs(track.lat[i] - wp.lat) < 1e-6 and abs(track.lon[i] - wp.lon) < 1e-6
    return float(track.t[i])


def test_rtz_calculated_schedule_gives_times_at_its_etas():
    etas = _calculated_etas(ALL_OPTIONAL.read_text())
    track = read_track(ALL_OPTIONAL)
    assert track.epoch == etas[0]
    assert track.route is None  # timed by its schedule, not free
    for wp, eta in zip(_waypoints(ALL_OPTIONAL.read_text()), etas):
        assert _track_time_at(track, wp) == pytest.approx((eta - etas[0]).total_seconds(), abs=1e-3)
    assert any("calculated" in r for r in track.report)


def test_rtz_manual_schedule_speeds_reproduce_the_calculated_etas(tmp_path):
    text = ALL_OPTIONAL.read_text()
    etas = _calculated_etas(text)
    path = tmp_path / "manual.rtz"
    path.write_text(re.sub(r"<calculated>.*?</calculated>", "", text, flags=re.S))
    track = read_track(path)
    assert any("manual" in r for r in track.report)
    for wp, eta in zip(_waypoints(text), etas):
        # the ECDIS rounded its ETAs to the second at 14 kn; a minute over weeks is 1e-5
        assert _track_time_at(track, wp) == pytest.approx((eta - etas[0]).total_seconds(), abs=60)


def test_rtz10_without_schedule_or_speed_is_refused():
    with pytest.raises(UserError) as err:
        read_track(MANDATORY_10)
    assert "--ship-speed" in err.value.message
    assert err.value.path.endswith("Rtz10Mandatory.rtz") and err.value.line is not None


def test_rtz10_with_a_ship_speed_takes_leg_length_over_speed():
    speed = 6.0
    track = read_track(MANDATORY_10, ship_speed_mps=speed)
    wps = track.route
    length = sum(leg_inverse(a.lat, a.lon, b.lat, b.lon, "rhumb")[0] for a, b in zip(wps[:-1], wps[1:]))
    assert track.t[-1] == pytest.approx(length / speed, rel=1e-9)
    assert [w.name for w in wps] == re.findall(r'id="(\d+)"', MANDATORY_10.read_text())


def test_rtz_leg_crossing_the_date_line_goes_the_short_way():
    track = read_track(MANDATORY_10, ship_speed_mps=6.0)
    a, b = track.route[0], track.route[1]   # 137 E to 158 W: across 180, not across Greenwich
    first_leg = track.t <= _track_time_at(track, b)
    lons = track.lon[first_leg]
    assert np.all((lons >= a.lon - 1e-9) | (lons <= b.lon + 1e-9))
    crossing = np.flatnonzero(np.abs(np.diff(lons)) > 180)
    assert len(crossing) == 1
    step_deg = np.abs(((np.diff(lons) + 180) % 360) - 180)
    assert step_deg.max() < 0.1  # no jump other than the wrap itself


def test_rtz_leg_speeds_are_used_when_there_is_no_schedule(tmp_path):
    text = MANDATORY_10.read_text().replace(
        '<waypoint id="2"> <position lat="22.2433308"   lon="-158.68618600"/> </waypoint>',
        '<waypoint id="2"> <position lat="22.2433308"   lon="-158.68618600"/>'
        ' <leg speedMin="10" speedMax="14"/> </waypoint>')
    path = tmp_path / "speeds.rtz"
    path.write_text(text)
    with pytest.raises(UserError):
        read_track(path)  # the other legs still have no speed
    for wid in ("43", "4", "0", "5"):
        text = re.sub(rf'(<waypoint id="{wid}">.*?/>)', r'\1 <leg speedMin="10" speedMax="14"/>', text, count=1)
    path.write_text(text)
    track = read_track(path)
    a, b = track.route[0], track.route[1]
    d, _ = leg_inverse(a.lat, a.lon, b.lat, b.lon, "rhumb")
    assert _track_time_at(track, b) == pytest.approx(d / (12 * KNOT), rel=1e-9)  # middle of [min, max]
    assert b.speed_mps == pytest.approx(12 * KNOT)


def test_rtz_invalid_xml_is_refused_with_its_line(tmp_path):
    path = tmp_path / "broken.rtz"
    lines = MANDATORY_10.read_text().splitlines()
    lines[6] = lines[6].replace("</waypoint>", "")
    path.write_text("\n".join(lines))
    with pytest.raises(UserError) as err:
        read_track(path, ship_speed_mps=5.0)
    assert "invalid XML" in err.value.message and err.value.line is not None


def test_rtz_schedule_naming_an_unknown_waypoint_is_refused(tmp_path):
    path = tmp_path / "unknown-id.rtz"
    path.write_text(ALL_OPTIONAL.read_text().replace('waypointId="43" eta', 'waypointId="99" eta'))
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "'99'" in err.value.message


DEFAULT_WP = TRACKS / "rtz/DefaultWaypoint.rtz"


def test_rtz12_with_schedule_reads():
    path = TRACKS / "rtz/RTZ1.2AllOptionalElementsAndAttributes.rtz"
    etas = _calculated_etas(path.read_text())
    track = read_track(path)
    assert track.epoch == etas[0]
    assert track.t[-1] == pytest.approx((etas[-1] - etas[0]).total_seconds(), abs=1e-3)


def test_rtz_default_waypoint_gives_each_missing_leg_attribute():
    track = read_track(DEFAULT_WP)
    wps = track.route
    # WP 2's own leg: Loxodrome at 6..8 kn; WP 3's: Loxodrome at the default 13..15 kn;
    # WP 6's: no geometry of its own, so the default Orthodrome, at the default speed
    t = [_track_time_at(track, w) for w in wps[:7]]
    d12 = leg_inverse(wps[0].lat, wps[0].lon, wps[1].lat, wps[1].lon, "rhumb")[0]
    d23 = leg_inverse(wps[1].lat, wps[1].lon, wps[2].lat, wps[2].lon, "rhumb")[0]
    d56 = leg_inverse(wps[4].lat, wps[4].lon, wps[5].lat, wps[5].lon, "great_circle")[0]
    assert t[1] - t[0] == pytest.approx(d12 / (7 * KNOT), rel=1e-6)
    assert t[2] - t[1] == pytest.approx(d23 / (14 * KNOT), rel=1e-6)
    assert t[5] - t[4] == pytest.approx(d56 / (14 * KNOT), rel=1e-6)
    transatlantic = (track.t > t[4]) & (track.t < t[5])
    assert np.ptp(track.heading_deg[transatlantic]) > 10  # a great circle turns as it goes


@pytest.mark.parametrize("name,words", [
    ("NonsenseGeometryTypeError.rtz", ["'Nonsense'", "Loxodrome"]),
    ("MissingWaypointIdError.rtz", ["without an id"]),
    ("ScheduleError.rtz", ["waypoint id '1'"]),
])
def test_rtz_standard_error_files_are_refused_with_a_message(name, words):
    with pytest.raises(UserError) as err:
        read_track(TRACKS / "rtz" / name, ship_speed_mps=6.0)
    assert name in str(err.value) and err.value.line is not None
    for w in words:
        assert w in err.value.message


def test_rtz_stay_without_etd_holds_the_ship_at_the_waypoint(tmp_path):
    text = ALL_OPTIONAL.read_text()
    text = re.sub(r"<calculated>.*?</calculated>", "", text, flags=re.S)
    text = text.replace('<scheduleElement waypointId="43" speed="14" />',
                        '<scheduleElement waypointId="43" speed="14" stay="PT6H" />')
    path = tmp_path / "stay.rtz"
    path.write_text(text)
    track = read_track(path)
    wp43 = _waypoints(text)[2]
    at = np.flatnonzero((np.abs(track.lat - wp43.lat) < 1e-9) & (np.abs(track.lon - wp43.lon) < 1e-9))
    assert track.t[at[-1]] - track.t[at[0]] == pytest.approx(6 * 3600, abs=60)
    np.testing.assert_allclose(track.speed_mps[at[:-1]], 0.0)


def test_rtz_without_schedule_leaves_at_its_validity_start(tmp_path):
    text = re.sub(r"<schedules>.*?</schedules>", "", ALL_OPTIONAL.read_text(), flags=re.S)
    path = tmp_path / "unscheduled.rtz"
    path.write_text(text)
    start = _utc(re.search(r'validityPeriodStart="([^"]+)"', text).group(1))
    track = read_track(path)
    assert track.epoch == start and track.route is not None
