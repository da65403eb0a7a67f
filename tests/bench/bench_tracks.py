"""Track reader speed: a long NMEA log, a CSV, a GPX route resampled, an ocean RTZ route.

Run: python tests/bench/bench_tracks.py   (prints figures; writes tests/bench/results/tracks.json)
Synthetic inputs of realistic size: one hour of a ship's receiver at 1 Hz (RMC, GGA, VTG, HDT
and an AIS sentence each second), the same hour as CSV, a 10 km survey route at 3 m/s.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from datetime import datetime, timedelta, timezone
from functools import reduce
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.tracks import read_track  # noqa: E402


def _nmea(body: str) -> str:
    return f"${body}*{reduce(lambda a, c: a ^ ord(c), body, 0):02X}"


def _dm(value: float, deg_digits: int) -> str:
    d = int(abs(value))
    return f"{d:0{deg_digits}d}{(abs(value) - d) * 60:07.4f}"


def make_inputs(folder: Path, seconds: int = 3600) -> dict[str, Path]:
    t0 = datetime(2026, 6, 14, 9, 0, tzinfo=timezone.utc)
    lat0, lon0, v = 47.98, -116.56, 3.0
    lines, rows = [], ["t,lat,lon,heading_deg,speed_mps"]
    for s in range(seconds):
        lat = lat0 + v * s / 111_200.0
        when = t0 + timedelta(seconds=s)
        hms, dmy = when.strftime("%H%M%S.00"), when.strftime("%d%m%y")
        pos = f"{_dm(lat, 2)},N,{_dm(-lon0, 3)},W"
        lines += [_nmea(f"GPRMC,{hms},A,{pos},5.83,0.4,{dmy},,,A"),
                  _nmea(f"GPGGA,{hms},{pos},1,09,0.9,4.0,M,-17.0,M,,"),
                  _nmea("GPVTG,0.4,T,,M,5.83,N,10.80,K,A"), _nmea("HEHDT,359.8,T"),
                  "!AIVDM,1,1,,B,13aGhtw0R<OJf=6LgQ?Ad1FF05`L,0*24"]
        rows.append(f"{when.isoformat()},{lat:.7f},{lon0},359.8,3.0")
    paths = {"nmea": folder / "hour.nmea", "csv": folder / "hour.csv", "gpx_route": folder / "route.gpx"}
    paths["nmea"].write_text("\n".join(lines) + "\n")
    paths["csv"].write_text("\n".join(rows) + "\n")
    pts = "".join(f'<rtept lat="{lat0 + 0.03 * (i % 2)}" lon="{lon0 + 0.002 * i}"/>' for i in range(4))
    paths["gpx_route"].write_text(f'<gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><rte>{pts}</rte></gpx>')
    return paths


def timed(fn, repeat: int = 3) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def main() -> None:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        paths = make_inputs(Path(tmp))
        for name, path, kwargs in [("nmea_1h_1hz", paths["nmea"], {}), ("csv_1h_1hz", paths["csv"], {}),
                                   ("gpx_route_10km", paths["gpx_route"], {"ship_speed_mps": 3.0})]:
            seconds, track = timed(lambda: read_track(path, **kwargs))
            results[name] = {"wall_s": round(seconds, 4), "fixes": len(track)}
            if path.suffix != ".gpx":
                lines = sum(1 for _ in path.open())
                results[name].update(lines=lines, lines_per_s=round(lines / seconds))
    rtz = ROOT / "tests/data/tracks/rtz/RTZ1.1AllOptionalElementsAndAttributes.rtz"
    seconds, track = timed(lambda: read_track(rtz))
    results["rtz_ocean_route"] = {"wall_s": round(seconds, 4), "samples": len(track)}
    for name, figures in results.items():
        print(f"{name:18s} " + "  ".join(f"{k}={v}" for k, v in figures.items()))
    out = ROOT / "tests/bench/results/tracks.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"benchmark": "tracks", "results": results}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
