"""The ship's trajectory as the readers deliver it and the planner consumes it."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

import numpy as np

from fleetplan.geodesy import Origin, geodetic_to_ned


@dataclass(frozen=True, eq=False)
class RouteWaypoint:
    """A waypoint of an untimed route (GPX route, RTZ without schedule)."""

    lat: float
    lon: float
    name: str = ""
    speed_mps: float | None = None  # planned speed on the leg that *ends* here, if the file gives it


@dataclass(frozen=True, eq=False)
class ShipTrack:
    """A timed ship trajectory: strictly increasing `t` (s since `epoch`, UTC).

    `heading_deg` is true heading (gyro when the file has it, else course over ground or the
    direction of travel); `heading_source` says which. `report` lists what the reader skipped or
    dropped (bad checksums, proprietary sentences, fixes whose time went backwards) so the
    command can tell the user. `route` keeps the waypoints when the track was built from an
    untimed route at an assumed speed, so the ship's schedule can be optimised.
    """

    epoch: datetime
    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    heading_deg: np.ndarray
    speed_mps: np.ndarray
    source: str = ""
    heading_source: str = "cog"
    report: tuple[str, ...] = ()
    route: tuple[RouteWaypoint, ...] | None = None

    def __len__(self) -> int:
        return len(self.t)

    def to_local(self, origin: Origin) -> "LocalTrack":
        n, e, _ = geodetic_to_ned(self.lat, self.lon, origin)
        return LocalTrack(t=np.asarray(self.t, float), north=n, east=e,
                          heading_deg=np.asarray(self.heading_deg, float),
                          speed_mps=np.asarray(self.speed_mps, float))


@dataclass(frozen=True, eq=False)
class LocalTrack:
    """The ship's reference point in the plan's local NED frame."""

    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    heading_deg: np.ndarray
    speed_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(north, east, heading_deg) at times `t`, linear in position, shortest-arc in heading."""
        t = np.asarray(t, float)
        n = np.interp(t, self.t, self.north)
        e = np.interp(t, self.t, self.east)
        h = np.unwrap(np.radians(self.heading_deg))
        return n, e, np.mod(np.degrees(np.interp(t, self.t, h)), 360.0)
