"""Key expressions under the fleet prefix (CONTRACTS.md)."""

from __future__ import annotations

import re

PREFIX = "fleetplan"
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
VEHICLE_TOPICS = ("mission", "cmd", "nav", "status")


def check_name(kind: str, name: str) -> str:
    """Fleet and vehicle names become key-expression chunks: no '/', '*', '$', '?', '#'."""
    if not _NAME.match(name or ""):
        raise ValueError(f"{kind} name '{name}' must be letters, digits, '_' or '-'")
    return name


def vehicle(fleet: str, name: str, topic: str) -> str:
    if topic not in VEHICLE_TOPICS:
        raise ValueError(f"unknown vehicle topic '{topic}'")
    return f"{PREFIX}/{check_name('fleet', fleet)}/vehicle/{check_name('vehicle', name)}/{topic}"


def all_vehicles(fleet: str, topic: str) -> str:
    return f"{PREFIX}/{check_name('fleet', fleet)}/vehicle/*/{topic}"


def ship_nav(fleet: str) -> str:
    return f"{PREFIX}/{check_name('fleet', fleet)}/ship/nav"


def alive(fleet: str, name: str | None = None) -> str:
    return f"{PREFIX}/{check_name('fleet', fleet)}/alive/{'*' if name is None else check_name('vehicle', name)}"


def fleet_cmd(fleet: str) -> str:
    """Fleet-wide commands (hold, abort, return) reach every vehicle at once."""
    return f"{PREFIX}/{check_name('fleet', fleet)}/cmd"


def sim(fleet: str, name: str, topic: str) -> str:
    """Dry runs only: the simulator's lockstep link to a vehicle's agent (`step`, `config`,
    `finish`; `act`, the agent's answer to each tick's `sim_steps`)."""
    return f"{PREFIX}/{check_name('fleet', fleet)}/sim/{check_name('vehicle', name)}/{topic}"


def sim_steps(fleet: str) -> str:
    """Dry runs only: each tick's readings for every vehicle, published by the simulator."""
    return f"{PREFIX}/{check_name('fleet', fleet)}/sim/steps"


def sim_clock(fleet: str) -> str:
    """Dry runs only: the simulated time, published by the simulator."""
    return f"{PREFIX}/{check_name('fleet', fleet)}/sim/clock"


def dispatcher(fleet: str, topic: str) -> str:
    """The dispatcher's own keys: `status` (queryable), `tick` (the simulator's lockstep in dry runs)."""
    return f"{PREFIX}/{check_name('fleet', fleet)}/dispatcher/{topic}"


def name_from_key(key: str) -> str | None:
    """The vehicle name in `fleetplan/<fleet>/vehicle/<name>/...` or `.../alive/<name>`."""
    parts = str(key).split("/")
    if len(parts) >= 4 and parts[2] in ("vehicle", "alive"):
        return parts[3]
    return None
