"""NMEA 0183 logs: heading source, faults skipped and counted, dates, merging, time going back."""

from __future__ import annotations

import re
from datetime import date, datetime, timezone

import numpy as np
import pytest

from fleetplan.errors import UserError
from fleetplan.tracks import detect_format, read_track
from tests.tracks_helpers import TRACKS, nmea

SAAB = TRACKS / "gpsd_saab-r4.log"
HUMMINBIRD = TRACKS / "gpsd_humminbird-M37.log"


def _fields(path, kind):
    return [line.split("*")[0].split(",") for line in path.read_text().splitlines()
            if re.match(rf"^\$..{kind},", line)]


def test_gyro_heading_hdt_is_preferred_over_course_over_ground():
    track = read_track(SAAB)
    hdt = {float(f[1]) for f in _fields(SAAB, "HDT")}
    cog = {float(f[8]) for f in _fields(SAAB, "RMC")}
    assert track.heading_source == "gyro"
    assert set(np.round(track.heading_deg, 6)) <= hdt
    assert not set(np.round(track.heading_deg, 6)) & (cog - hdt)


def test_course_over_ground_is_used_when_the_log_has_no_gyro(tmp_path):
    path = tmp_path / "no-gyro.log"
    path.write_text("\n".join(l for l in SAAB.read_text().splitlines() if "HDT" not in l))
    track = read_track(path)
    cog = [float(f[8]) for f in _fields(SAAB, "RMC")]
    assert track.heading_source == "cog"
    np.testing.assert_allclose(track.heading_deg, cog, atol=1e-9)


def test_sentences_of_one_instant_merge_into_one_fix():
    rmc_times = {f[1].split(".")[0] for f in _fields(SAAB, "RMC")}
    track = read_track(SAAB)
    assert len(track) == len(rmc_times)
    np.testing.assert_allclose(np.diff(track.t), 1.0)


def test_ais_and_proprietary_sentences_are_skipped_and_counted():
    lines = SAAB.read_text().splitlines()
    ais = sum(1 for l in lines if l.startswith("!"))
    proprietary = sum(1 for l in lines if l.startswith("$P"))
    report = " | ".join(read_track(SAAB).report)
    assert f"skipped {ais} AIS sentences" in report
    assert f"skipped {proprietary} proprietary sentences" in report


def test_bad_checksums_are_skipped_and_counted(tmp_path):
    lines = SAAB.read_text().splitlines()
    corrupted = 0
    for i, line in enumerate(lines):
        if line.startswith("$GPRMC") and corrupted < 3:
            # a corrupted latitude that keeps the old checksum must not reach the track
            lines[i] = line.replace(",5012.", ",5912.", 1)
            corrupted += 1
    path = tmp_path / "corrupt.nmea"
    path.write_text("\n".join(lines))
    track = read_track(path)
    assert "skipped 3 sentences with bad checksums" in " | ".join(track.report)
    assert np.all(np.abs(track.lat - 50.213) < 0.001)  # GGA still gives those fixes


def test_a_fix_whose_time_goes_backwards_is_dropped_and_reported():
    lines = HUMMINBIRD.read_text().splitlines()
    # the times of day of the fix sentences, in log order: find where the clock steps back
    tod = []
    for l in lines:
        m = re.match(r"^\$IN(RMC|GGA),(\d{6})", l) or re.match(r"^\$INGLL,(?:[^,]*,){4}(\d{6})", l)
        if m:
            tod.append(int(m.groups()[-1]))
    peak = max(tod)
    expected = sum(1 for t in tod[tod.index(peak) + 1:] if t < peak)
    assert expected > 0
    track = read_track(HUMMINBIRD)
    report = " | ".join(track.report)
    assert f"dropped {expected} fixes whose time went backwards" in report
    last = track.epoch.timestamp() + track.t[-1]
    hh, mm, ss = peak // 10000, peak // 100 % 100, peak % 100
    assert datetime.fromtimestamp(last, timezone.utc).time().isoformat() == f"{hh:02d}:{mm:02d}:{ss:02d}"


def test_gga_takes_its_date_from_a_later_rmc_across_midnight(tmp_path):
    path = tmp_path / "midnight.nmea"
    path.write_text("\n".join([
        nmea("GPGGA,235959.00,5000.0000,N,00100.0000,W,1,08,1.0,5.0,M,,,,"),
        nmea("GPRMC,000000.00,A,5000.0010,N,00100.0000,W,5.0,0.0,150626,,,A"),
        nmea("GPGGA,000001.00,5000.0020,N,00100.0000,W,1,08,1.0,5.0,M,,,,"),
    ]) + "\n")
    track = read_track(path)
    assert track.epoch == datetime(2026, 6, 14, 23, 59, 59, tzinfo=timezone.utc)
    np.testing.assert_allclose(track.t, [0.0, 1.0, 2.0])


def test_gga_after_midnight_rolls_the_date_forward(tmp_path):
    path = tmp_path / "rollover.nmea"
    path.write_text("\n".join([
        nmea("GPZDA,235959.00,14,06,2026,00,00"),
        nmea("GPGGA,235959.00,5000.0000,N,00100.0000,W,1,08,1.0,5.0,M,,,,"),
        nmea("GPGGA,000001.00,5000.0020,N,00100.0000,W,1,08,1.0,5.0,M,,,,"),
    ]) + "\n")
    track = read_track(path)
    assert track.epoch.date() == date(2026, 6, 14)
    np.testing.assert_allclose(track.t, [0.0, 2.0])


def test_a_log_without_any_date_reads_with_a_nominal_date_reported(tmp_path):
    path = tmp_path / "gga-only.nmea"
    path.write_text("\n".join(nmea(f"GNGGA,1200{s:02d}.00,5000.{s:04d},N,00100.0000,W,1,08,1.0,5.0,M,,,,")
                              for s in range(5)) + "\n")
    track = read_track(path)
    assert len(track) == 5 and track.heading_source == "travel"
    assert any("no RMC or ZDA" in r for r in track.report)
    assert abs(track.heading_deg[2]) < 1e-6 or abs(track.heading_deg[2] - 360) < 1e-6  # due north


def test_sentences_behind_a_logger_prefix_are_read(tmp_path):
    path = tmp_path / "prefixed.txt"
    path.write_text("\n".join(f"2026-06-14T12:00:{s:02d}Z " +
                              nmea(f"GPRMC,1200{s:02d}.00,A,5000.{s:04d},N,00100.0000,W,2.0,0.0,140626,,,A")
                              for s in range(4)) + "\n")
    assert detect_format(path) == "nmea"
    assert len(read_track(path)) == 4


def test_a_log_with_only_bad_checksums_has_no_usable_fixes(tmp_path):
    path = tmp_path / "all-bad.nmea"
    path.write_text("\n".join(l[:-2] + "00" for l in SAAB.read_text().splitlines()
                              if l.startswith("$GP")) + "\n")
    with pytest.raises(UserError) as err:
        read_track(path)
    assert "no usable fixes" in str(err.value) and "bad checksums" in str(err.value)
    assert err.value.path == str(path)


def test_a_checksum_valid_fix_out_of_range_is_refused_with_its_line(tmp_path):
    path = tmp_path / "range.nmea"
    path.write_text("\n".join([
        nmea("GPRMC,120000.00,A,5000.0000,N,00100.0000,W,2.0,0.0,140626,,,A"),
        nmea("GPRMC,120001.00,A,9100.0000,N,00100.0000,W,2.0,0.0,140626,,,A"),
    ]) + "\n")
    with pytest.raises(UserError) as err:
        read_track(path)
    assert err.value.line == 2 and "latitude" in err.value.message


def test_a_lone_fix_whose_time_jumps_ahead_is_dropped_not_the_rest_of_the_log(tmp_path):
    times = ["120000", "120001", "125959", "120002", "120003", "120004"]
    path = tmp_path / "glitch.nmea"
    path.write_text("\n".join(nmea(f"GPRMC,{t}.00,A,5000.{i:04d},N,00100.0000,W,2.0,0.0,140626,,,A")
                              for i, t in enumerate(times)) + "\n")
    track = read_track(path)
    np.testing.assert_allclose(track.t, [0, 1, 2, 3, 4])
    assert any("jumped ahead" in r for r in track.report)


def test_positions_the_receiver_flags_invalid_are_skipped_and_counted(tmp_path):
    path = tmp_path / "invalid.nmea"
    path.write_text("\n".join([
        nmea("GPRMC,120000.00,V,5000.0000,N,00100.0000,W,,,140626,,,N"),
        nmea("GPGGA,120000.00,5000.0000,N,00100.0000,W,0,00,99.9,,M,,,,"),
        nmea("GPRMC,120001.00,A,5000.0010,N,00100.0000,W,2.0,0.0,140626,,,A"),
        nmea("GPRMC,120002.00,A,5000.0020,N,00100.0000,W,2.0,0.0,140626,,,A"),
    ]) + "\n")
    track = read_track(path)
    assert len(track) == 2
    assert any(r.startswith("skipped 2 positions flagged invalid") for r in track.report)


def test_a_second_receiver_in_the_log_does_not_make_fixes_jump(tmp_path):
    path = tmp_path / "two-receivers.nmea"
    lines = []
    for s in range(6):
        lines.append(nmea(f"GPRMC,1200{s:02d}.00,A,5000.{s:04d},N,00100.0000,W,2.0,0.0,140626,,,A"))
        if s < 3:  # a second receiver whose clock is half a second ahead
            lines.append(nmea(f"INGGA,1200{s:02d}.50,5000.{s:04d},N,00100.0005,W,1,08,1.0,5.0,M,,,,"))
        lines.append(nmea("HEHDT,10.0,T"))
    path.write_text("\n".join(lines) + "\n")
    track = read_track(path)
    np.testing.assert_allclose(track.t, np.arange(6.0))
    assert track.heading_source == "gyro"
    assert any("talker GP" in r for r in track.report)


def test_one_receiver_using_two_talker_ids_keeps_every_sentence(tmp_path):
    path = tmp_path / "gn-gp.nmea"
    lines = []
    for s in range(4):
        lines.append(nmea(f"GNRMC,1200{s:02d}.00,A,5000.{s:04d},N,00100.0000,W,2.0,0.0,140626,,,A"))
        lines.append(nmea(f"GPGGA,1200{s:02d}.00,5000.{s:04d},N,00100.0000,W,1,08,1.0,5.0,M,,,,"))
        lines.append(nmea(f"GPGGA,1200{s:02d}.00,5000.{s:04d},N,00100.0000,W,1,08,1.0,5.0,M,,,,"))
    path.write_text("\n".join(lines) + "\n")
    track = read_track(path)
    assert track.epoch.date() == date(2026, 6, 14) and len(track) == 4
    assert not any("talker" in r for r in track.report)


def test_a_date_sentence_slightly_ahead_does_not_drop_the_next_fix(tmp_path):
    path = tmp_path / "zda-ahead.nmea"
    path.write_text("\n".join([
        nmea("GPRMC,120000.00,A,5000.0000,N,00100.0000,W,2.0,0.0,140626,,,A"),
        nmea("GPZDA,120001.00,14,06,2026,00,00"),
        nmea("GPRMC,120000.90,A,5000.0010,N,00100.0000,W,2.0,0.0,140626,,,A"),
        nmea("GPRMC,120001.90,A,5000.0020,N,00100.0000,W,2.0,0.0,140626,,,A"),
    ]) + "\n")
    track = read_track(path)
    np.testing.assert_allclose(track.t, [0.0, 0.9, 1.9])


def test_fixes_at_a_receivers_default_date_are_dropped_before_the_true_date(tmp_path):
    path = tmp_path / "cold-start.nmea"
    lines = [nmea(f"GPRMC,0000{s:02d}.00,A,5000.0000,N,00100.0000,W,0.0,0.0,060180,,,A") for s in range(2)]
    lines += [nmea(f"GPRMC,1200{s:02d}.00,A,5000.{s:04d},N,00100.0000,W,2.0,0.0,140626,,,A") for s in range(5)]
    path.write_text("\n".join(lines) + "\n")
    track = read_track(path)
    assert track.epoch == datetime(2026, 6, 14, 12, 0, 0, tzinfo=timezone.utc) and len(track) == 5
    assert any("leap in time" in r for r in track.report)


def test_a_silent_gyro_lends_its_heading_to_no_more_than_a_short_gap(tmp_path):
    path = tmp_path / "gyro-gap.nmea"
    lines = []
    for s in range(40):
        lines.append(nmea(f"GPRMC,1200{s:02d}.00,A,5000.{s:04d},N,00100.0000,W,5.0,20.0,140626,,,A"))
        if s < 5 or s >= 35:  # the gyro falls silent for 30 s
            lines.append(nmea("HEHDT,10.0,T"))
    path.write_text("\n".join(lines) + "\n")
    track = read_track(path)
    assert track.heading_source == "cog"          # most fixes have only course over ground
    np.testing.assert_allclose(track.heading_deg[:5], 10.0)
    np.testing.assert_allclose(track.heading_deg[10:30], 20.0)
    np.testing.assert_allclose(track.heading_deg[35:], 10.0)
    assert any("gyro for" in r and "cog for" in r for r in track.report)


def test_ths_true_heading_is_read_as_gyro_and_its_invalid_mode_ignored(tmp_path):
    path = tmp_path / "ths.nmea"
    lines = []
    for s in range(4):
        lines.append(nmea(f"GPRMC,1200{s:02d}.00,A,5000.{s:04d},N,00100.0000,W,5.0,20.0,140626,,,A"))
        lines.append(nmea(f"GPTHS,{12.5 if s != 2 else 99.0},{'A' if s != 2 else 'V'}"))
    path.write_text("\n".join(lines) + "\n")
    track = read_track(path)
    assert track.heading_source == "gyro"
    np.testing.assert_allclose(track.heading_deg, 12.5)


def test_rmc_whose_mode_says_not_valid_gives_no_fix(tmp_path):
    path = tmp_path / "mode-n.nmea"
    path.write_text("\n".join([
        nmea("GPRMC,120000.00,A,5000.0000,N,00100.0000,W,2.0,0.0,140626,,,N"),
        nmea("GPRMC,120001.00,A,5000.0010,N,00100.0000,W,2.0,0.0,140626,,,A"),
        nmea("GPRMC,120002.00,A,5000.0020,N,00100.0000,W,2.0,0.0,140626,,,D"),
    ]) + "\n")
    track = read_track(path)
    assert len(track) == 2 and track.t[-1] == 1.0
