"""The Earth's main field from IGRF-14 (ppigrf) at a site and date.

Real sites differ from the model by hundreds of nT: use this for declination and as a starting
value, and measure the ambient field where it matters (CONTRACTS.md: `b_anomaly_nT`).
"""

from __future__ import annotations

from datetime import datetime
from functools import lru_cache

import numpy as np
import ppigrf


def earth_field_ned(lat_deg: float, lon_deg: float, when: datetime, alt_m: float = 0.0) -> np.ndarray:
    """Main field (north, east, down) in nT; ppigrf returns (east, north, up) with height in km."""
    be, bn, bu = ppigrf.igrf(lon_deg, lat_deg, alt_m / 1000.0, when.replace(tzinfo=None))
    return np.array([float(np.ravel(bn)[0]), float(np.ravel(be)[0]), -float(np.ravel(bu)[0])])


@lru_cache(maxsize=64)  # evaluating IGRF costs ~30 ms; a mission asks for one site many times
def declination_deg(lat_deg: float, lon_deg: float, when: datetime) -> float:
    """Magnetic declination, degrees east of true north (true = magnetic + declination)."""
    n, e, _ = earth_field_ned(lat_deg, lon_deg, when)
    return float(np.degrees(np.arctan2(e, n)))


def inclination_deg(lat_deg: float, lon_deg: float, when: datetime) -> float:
    """Dip angle, degrees below horizontal (positive in the northern hemisphere)."""
    n, e, d = earth_field_ned(lat_deg, lon_deg, when)
    return float(np.degrees(np.arctan2(d, np.hypot(n, e))))
