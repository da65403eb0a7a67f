"""Geodetic (WGS-84 lat/lon, degrees) <-> local NED metres about a plan origin.

The one place frames meet; pymap3d does the geodesy. Depth is positive down, so geodetic
altitude is -depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class Origin:
    lat: float  # degrees, WGS-84
    lon: float  # degrees

    def to_json(self) -> dict:
        return {"lat": self.lat, "lon": self.lon}


def geodetic_to_ned(lat_deg, lon_deg, origin: Origin, depth_m=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(north, east, down) metres of points about `origin` (at the surface)."""
    n, e, d = pymap3d.geodetic2ned(np.asarray(lat_deg, float), np.asarray(lon_deg, float),
                                   -np.asarray(depth_m, float), origin.lat, origin.lon, 0.0)
    return np.asarray(n), np.asarray(e), np.asarray(d)


def ned_to_geodetic(north_m, east_m, origin: Origin, down_m=0.0) -> tuple[np.ndarray, np.ndarray]:
    """(lat, lon) degrees of local points about `origin`."""
    lat, lon, _alt = pymap3d.ned2geodetic(np.asarray(north_m, float), np.asarray(east_m, float),
                                          np.asarray(down_m, float), origin.lat, origin.lon, 0.0)
    return np.asarray(lat), np.asarray(lon)


def wrap_deg(angle_deg):
    """Heading in [0, 360)."""
    return np.mod(angle_deg, 360.0)


def wrap_pi(angle_rad):
    """Angle difference in [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi
