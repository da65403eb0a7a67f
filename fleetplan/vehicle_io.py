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
- `node_report`: another vehicle's nav report (`node_report_row`), as the fleet's link carries it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol


class SensorReading(NamedTuple):
    stream: str   # "compass", "depth", "ranges", "ship", ...
    row: dict     # column -> value, "t" included


REPORT_BYTES = 32     # one nav report on the acoustic link: name, t, position, depth, heading, speed, mode


def node_report_row(name: str, report: dict) -> dict:
    """The `node_report` row its neighbours receive of vehicle `name`'s nav report (an agent's
    `report()`: CONTRACTS.md's `nav` fields)."""
    return {"t": report["t"], "name": name, "north_m": report["north"], "east_m": report["east"],
            "depth_m": report["depth"], "heading_deg": report["heading_deg"], "speed_mps": report["speed"]}


def arrival_order(blocks) -> tuple[list[int], list[int], list[int]]:
    """The rows of column blocks [(stream, column names, columns)] (a driver's readings as
    columns, e.g. `sim_stub.world.World._take`) in order of arrival, as (order, owner, first):
    `order` the row numbers counted over all blocks, block after block, sorted by arrival time
    (a message's `t_received`, else its `t`; ties keep the blocks' order: a stable sort),
    `owner[k]` the block of row k, `first[b]` the number of block b's first row. The one rule
    for every route readings take (one SensorReading per row, a Zenoh step's rows, the
    filter's column blocks), so that they all see the same sequence."""
    keys: list = []
    owner: list[int] = []
    first: list[int] = []
    for b, (_, names, cols) in enumerate(blocks):
        first.append(len(keys))
        names = tuple(names)
        col = cols[names.index("t_received")] if "t_received" in names else cols[names.index("t")]
        keys += col
        owner += [b] * len(col)
    if len(keys) < 2:
        return list(range(len(keys))), owner, first
    return sorted(range(len(keys)), key=keys.__getitem__), owner, first


def readings_from(blocks) -> list[SensorReading]:
    """Column blocks [(stream, column names, columns)] as one SensorReading per row, in order
    of arrival (`arrival_order`: a message carries its send time `t` and its arrival
    `t_received`): what a driver's `read` gives when its readings come as columns."""
    out: list[SensorReading] = []
    for stream, names, cols in blocks:
        names = tuple(names)
        out += [SensorReading(stream, dict(zip(names, vals))) for vals in zip(*cols)]
    if len(out) < 2:
        return out
    return [out[k] for k in arrival_order(blocks)[0]]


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
