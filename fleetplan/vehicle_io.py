"""The one interface between a vehicle agent and the vehicle it drives (simulated or real).

Sensors in: `SensorReading`s, each one row of a vehicle-log stream (CONTRACTS.md columns, body
frame x forward / y starboard / z down), so what an agent receives is exactly what a log holds.
Actuators out: `Actuators`.

Sign conventions (SI): `rudder_rad` > 0 turns the vehicle to starboard (heading increases);
`elevator_rad` > 0 pitches the nose down (the vehicle dives); `rpm` > 0 drives it ahead.
Besides the sensor streams of `fleetplan.vlog.STREAMS`, a driver may deliver:
- `ship`: `t, north_m, east_m, heading_deg, speed_mps` (the ship's reported position, received
  over the acoustic link or radio), and
- `beacons`: transponder positions, as in `beacons.csv`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol


class SensorReading(NamedTuple):
    stream: str   # "compass", "depth", "ranges", "ship", ...
    row: dict     # column -> value, "t" included


@dataclass(frozen=True)
class Actuators:
    rpm: float = 0.0
    rudder_rad: float = 0.0
    elevator_rad: float = 0.0


class VehicleDriver(Protocol):
    """What an agent needs from a vehicle: new readings, and a place to send commands."""

    name: str

    def read(self) -> list[SensorReading]:
        """Readings that arrived since the last call, in time order."""

    def command(self, actuators: Actuators) -> None:
        """Set the actuators until the next command."""
