"""Make the bundled mission's ship track: a four-heading ranging pattern (cloverleaf).

    python missions/bundled/make_track.py            # rewrites ship_track.csv beside this file
    python missions/bundled/make_track.py --nmea X   # also writes the same track as NMEA 0183

The ship (60 m, 2.5 m/s) steams north from well south of the range (the track spans the whole
mission: see LEAD_IN_M) through the range centre, then makes 270° cloverleaf
turns of 150 m radius to cross the centre heading east, south and west. A real ship does not
follow a ruled line: the track sways a little about its intended path (0.5 m, period 3 min),
its gyro heading yaws about the course (0.2°, 20 s period, plus 0.05° noise) and the GPS fix
is good to a few centimetres. The random parts are seeded, so the file is reproducible.
"""

from __future__ import annotations

import argparse
import math
from datetime import datetime, timedelta, timezone
from functools import reduce
from pathlib import Path

import numpy as np

from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.transit import Pose, advance, dubins

HERE = Path(__file__).resolve().parent
CENTRE = Origin(47.9950, -116.5350)        # Lake Pend Oreille, off Bayview (the paper's range)
EPOCH = datetime(2026, 6, 15, 9, 0, 0, tzinfo=timezone.utc)
SPEED_MPS = 2.5
TURN_RADIUS_M = 150.0
HALF_LEG_M = 220.0                          # each pass runs this far either side of the centre
# The track covers the whole mission, from before the first vehicle launches to after the last
# recovers (the planner's clock starts with the track): the ship steams in from 1.6 km south
# while the vehicles transit and calibrate, and runs on west after the last pass.
LEAD_IN_M = 1400.0                          # extra straight before the first pass
RUN_OFF_M = 1400.0                          # and after the last
# The passes keep the sway, yaw and speed phases they had when the track began 320 m before
# the first pass (the lead-in was lengthened only to cover the mission): the extension is
# added before and after them, it does not re-time what the ship does over the range.
PHASE_LEAD_IN_M = 320.0
DT_S = 1.0


def pattern(headings_deg=(0.0, 90.0, 180.0, 270.0), half_leg_m: float = HALF_LEG_M,
            lead_in_m: float = LEAD_IN_M, run_off_m: float = RUN_OFF_M) -> list[tuple[Pose, float]]:
    """(start pose, length) of each straight leg: one through the centre per heading."""
    legs = []
    for k, h in enumerate(headings_deg):
        th = math.radians(h)
        extra_before = lead_in_m if k == 0 else 0.0
        extra_after = run_off_m if k == len(headings_deg) - 1 else 0.0
        d = half_leg_m + extra_before
        legs.append((Pose(-d * math.cos(th), -d * math.sin(th), th), 2 * half_leg_m + extra_before + extra_after))
    return legs


def centreline(legs, turn_radius_m: float = TURN_RADIUS_M, step_m: float = 0.25):
    """(north, east, course) of the intended path every step_m metres: legs joined by the
    shortest turns of the ship's turning radius."""
    pts = []
    for k, (start, length) in enumerate(legs):
        p = start
        s = np.arange(0.0, length, step_m)
        pts += [(p.n + si * math.cos(p.theta), p.e + si * math.sin(p.theta), p.theta) for si in s]
        end = p.ahead(length)
        if k + 1 < len(legs):
            turn = dubins(end, legs[k + 1][0], turn_radius_m)[0]
            q = end
            for seg in turn:
                for si in np.arange(0.0, seg.length, step_m):
                    a = advance(q, seg, si)
                    pts.append((a.n, a.e, a.theta))
                q = advance(q, seg, seg.length)
        else:
            pts.append((end.n, end.e, end.theta))
    arr = np.array(pts)
    return arr[:, 0], arr[:, 1], np.unwrap(arr[:, 2])


def make(seed: int = 2009, *, headings_deg=(0.0, 90.0, 180.0, 270.0), half_leg_m: float = HALF_LEG_M,
         turn_radius_m: float = TURN_RADIUS_M, lead_in_m: float = LEAD_IN_M, run_off_m: float = RUN_OFF_M,
         speed_mps: float = SPEED_MPS, centre: Origin = CENTRE):
    """(t, lat, lon, heading_deg, speed_mps) of the ship, 1 Hz."""
    rng = np.random.default_rng(seed)
    n, e, course = centreline(pattern(headings_deg, half_leg_m, lead_in_m, run_off_m), turn_radius_m)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])
    # speed varies by ~1 % over minutes, as a ship's does with wind and waves
    t_end = s[-1] / speed_mps
    t = np.arange(0.0, t_end, DT_S)
    tp = t - (lead_in_m - PHASE_LEAD_IN_M) / speed_mps      # the periodic terms' clock
    speed = speed_mps * (1.0 + 0.01 * np.sin(2 * math.pi * tp / 400.0 + 0.3))
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * DT_S)])
    keep = dist <= s[-1]
    t, tp, speed, dist = t[keep], tp[keep], speed[keep], dist[keep]
    pn, pe = np.interp(dist, s, n), np.interp(dist, s, e)
    crs = np.interp(dist, s, course)
    # lateral sway about the intended path, and the heading it implies
    sway = 0.5 * np.sin(2 * math.pi * tp / 180.0)
    sway_rate = 0.5 * 2 * math.pi / 180.0 * np.cos(2 * math.pi * tp / 180.0)
    pn = pn - sway * np.sin(crs)
    pe = pe + sway * np.cos(crs)
    track_course = crs + np.arctan2(sway_rate, speed)
    yaw = np.radians(0.2) * np.sin(2 * math.pi * tp / 20.0 + 1.0)
    heading = np.degrees(track_course + yaw) + rng.normal(0.0, 0.05, len(t))
    pn = pn + rng.normal(0.0, 0.03, len(t))
    pe = pe + rng.normal(0.0, 0.03, len(t))
    lat, lon = ned_to_geodetic(pn, pe, centre)
    return t, np.asarray(lat), np.asarray(lon), np.mod(heading, 360.0), speed


def write_csv(path: Path, t, lat, lon, heading, speed) -> None:
    with open(path, "w") as fh:
        fh.write("# bundled ranging pattern: 60 m ship at 2.5 m/s, passes at 0, 90, 180, 270 deg over "
                 f"{CENTRE.lat}, {CENTRE.lon}\n# generated by missions/bundled/make_track.py (seeded)\n")
        fh.write("time,lat,lon,heading_deg,speed_mps\n")
        for ti, la, lo, h, sp in zip(t, lat, lon, heading, speed):
            stamp = (EPOCH + timedelta(seconds=float(ti))).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"
            fh.write(f"{stamp},{la:.8f},{lo:.8f},{h:.2f},{sp:.3f}\n")


def _nmea(body: str) -> str:
    checksum = reduce(lambda a, c: a ^ ord(c), body, 0)
    return f"${body}*{checksum:02X}"


def _dm(value: float, is_lat: bool) -> tuple[str, str]:
    hemi = ("N" if value >= 0 else "S") if is_lat else ("E" if value >= 0 else "W")
    v = abs(value)
    deg = int(v)
    minutes = (v - deg) * 60.0
    text = f"{deg:02d}{minutes:09.6f}" if is_lat else f"{deg:03d}{minutes:09.6f}"
    return text, hemi


def write_nmea(path: Path, t, lat, lon, heading, speed) -> None:
    """The same track as a receiver log: RMC + GGA + HDT each second, checksums correct."""
    lines = []
    for ti, la, lo, h, sp in zip(t, lat, lon, heading, speed):
        when = EPOCH + timedelta(seconds=float(ti))
        hms = when.strftime("%H%M%S.") + f"{when.microsecond // 10000:02d}"
        dmy = when.strftime("%d%m%y")
        lat_s, ns = _dm(la, True)
        lon_s, ew = _dm(lo, False)
        knots = sp / 0.514444
        lines.append(_nmea(f"GPRMC,{hms},A,{lat_s},{ns},{lon_s},{ew},{knots:.2f},{h:.1f},{dmy},,,D"))
        lines.append(_nmea(f"GPGGA,{hms},{lat_s},{ns},{lon_s},{ew},2,10,0.8,1.0,M,-20.0,M,,"))
        lines.append(_nmea(f"HEHDT,{h:.2f},T"))
    path.write_text("\r\n".join(lines) + "\r\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "ship_track.csv")
    ap.add_argument("--nmea", type=Path, help="also write the track as NMEA 0183")
    args = ap.parse_args(argv)
    data = make()
    write_csv(args.out, *data)
    if args.nmea:
        write_nmea(args.nmea, *data)
    print(f"wrote {args.out} ({len(data[0])} fixes, {data[0][-1] / 60:.1f} min)")


if __name__ == "__main__":
    main()
