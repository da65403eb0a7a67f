"""The survey spec (TOML; tables [survey], [fleet], [ship], optional [area]; CONTRACTS.md).

Domain types here; `load_spec(path)` reads and validates a file, naming the key of any problem.
Angles in degrees as in the file (names say so); everything else SI.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class LatLon:
    lat: float
    lon: float


@dataclass(frozen=True)
class Transponder:
    id: str
    x: float  # ship frame, m toward the bow
    y: float  # m to starboard
    z: float  # m down


@dataclass(frozen=True)
class SurveySection:
    headings_deg: tuple[float, ...]
    depth_m: float
    lane_spacing_m: float = 3.0
    lanes: int = 7
    sample_spacing_m: float = 1.0
    extent_m: tuple[float, float] = (-60.0, 60.0)  # [aft, fore] about the ship's reference point
    position_tolerance_m: float = 1.0
    depth_tolerance_m: float = 1.0
    direction: str = "reciprocal"                    # or "same"
    run_in_m: float = 40.0
    run_out_m: float = 20.0
    calibration: bool = False
    # additions documented in docs/inputs.md
    centre: LatLon | None = None                     # range centre each pass's gate must cross
    heading_tolerance_deg: float = 10.0              # how far a leg's heading may be from the requested one
    min_pass_separation_s: float = 0.0


@dataclass(frozen=True)
class FleetSection:
    vehicles: tuple[str, ...]
    speed_mps: tuple[float, float, float] = (0.8, 1.5, 2.0)  # min, cruise, max
    turn_radius_m: float = 8.0
    min_separation_m: float = 2.0
    endurance_s: float = 4 * 3600.0
    launch: LatLon | None = None
    # energy model for timing optimisation: P = hotel_power_w + drag_k * v**3 (W, v in m/s)
    hotel_power_w: float = 10.0
    drag_k: float = 4.0


@dataclass(frozen=True)
class ShipSection:
    length_m: float = 60.0
    beam_m: float = 10.0
    draft_m: float = 3.0
    transponders: tuple[Transponder, ...] = ()
    speed_mps: tuple[float, float] | None = None     # [min, max] when the ship's schedule is free


@dataclass(frozen=True)
class AreaSection:
    polygon: tuple[LatLon, ...] = ()
    keep_out: tuple[tuple[LatLon, ...], ...] = ()


@dataclass(frozen=True)
class SurveySpec:
    survey: SurveySection
    fleet: FleetSection
    ship: ShipSection = field(default_factory=ShipSection)
    area: AreaSection = field(default_factory=AreaSection)
    source: str = ""
