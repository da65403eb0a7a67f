"""Parameter files for the world: vehicle models, ship magnetic models, sensor/world settings.

Each file is TOML, merged over built-in defaults (the same numbers as the files under
`missions/`, so a checkout and an installed package agree). Unknown keys are errors that name
the file and key: a misspelt noise figure silently ignored would make a dry run lie.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from fleetplan.errors import UserError

MISSIONS = Path(__file__).resolve().parents[1] / "missions"

# Sensor and world settings (missions/sim/default.toml mirrors these).
SIM_DEFAULTS: dict[str, Any] = {
    "world": {"dt_s": 0.1, "chunk_s": 30.0, "vehicle": "auv", "ship_model": "generic_60m",
              "truth_rate_hz": 10.0,
              "deliver": ["compass", "attitude", "depth", "speed", "imu", "gps", "ranges", "beacons", "ship"]},
    "water": {"current_ne_mps": [0.05, 0.02], "tidal_amplitude_mps": 0.02, "tidal_period_s": 44712.0,
              "gradient_per_s": [[0.0, 0.0], [0.0, 0.0]], "sound_speed_mps": 1482.0},
    "earth": {"site_offset_nt": [150.0, -80.0, -300.0], "drift_amplitude_nt": 15.0,
              "drift_period_s": 21600.0, "drift_rate_nt_per_h": 2.0},
    "compass": {"rate_hz": 4.0, "noise_deg": 0.25, "bias_sigma_deg": 0.3, "deviation_deg": 0.3},
    "attitude": {"rate_hz": 4.0, "noise_deg": 0.15, "bias_sigma_deg": 0.2},
    "depth": {"rate_hz": 4.0, "noise_m": 0.044, "bias_sigma_m": 0.03},
    "speed": {"rate_hz": 4.0, "noise_mps": 0.02, "scale_sigma": 0.04, "offset_sigma_mps": 0.01},
    "imu": {"rate_hz": 20.0, "gyro_noise_dps": 0.0006, "gyro_bias_sigma_dps": 0.01,
            "accel_noise_ug": 50.0, "accel_bias_sigma_ug": 500.0},
    "gps": {"rate_hz": 1.0, "noise_m": 2.0, "max_depth_m": 0.3},
    "ranging": {"mode": "round_trip", "interval_s": 2.0, "turnaround_s": 0.05, "timing_noise_s": 5e-5,
                "sound_speed_error_mps": 3.0, "drop_probability": 0.05, "drop_per_km": 0.4,
                "max_range_m": 2000.0, "outlier_probability": 0.02, "outlier_poor_geometry": 0.10,
                "outlier_min_m": 2.0, "outlier_max_m": 15.0, "clock_drift_ppm": 0.0,
                "beacons": []},
    "magnetometer": {"rate_hz": 50.0, "adc_rate_hz": 12500.0, "lsb_nt": 200000.0 / 65536.0,
                     "range_nt": 100000.0, "noise_nt": 40.0, "flicker_nt": 13.0,
                     "flicker_tau_s": 0.8, "gaps": [], "gap_rate_per_h": 0.0, "gap_length_s": 2.0},
    "ship": {"late_s": [], "speed_error": 0.0, "wander_m": 0.0, "wander_period_s": 300.0,
             "heading_wobble_deg": 0.0, "gps_noise_m": 0.5, "heading_noise_deg": 0.2,
             "report_rate_hz": 1.0, "broadcast_s": 5.0},
    "link": {"slot_s": 1.0, "bytes_per_slot": 32, "loss_at_1km": 0.3, "base_loss": 0.02,
             "max_range_m": 3000.0, "radio_latency_s": 0.05, "radio_loss": 0.001},
    "pilings": [],
    # where and when a world without a plan is (default: the paper's Bayview test range)
    "site": {"lat": 47.98, "lon": -116.56, "epoch": "2009-10-01T17:00:00Z"},
}

VEHICLE_DEFAULTS: dict[str, Any] = {
    "vehicle": {"name": "auv", "length_m": 1.0, "diameter_m": 0.1},
    "propulsion": {"speed_per_rpm": 0.001, "max_rpm": 2500.0, "surge_time_constant_s": 1.5,
                   "cruise_speed_mps": 1.5},
    "steering": {"max_rudder_rad": 0.35, "turn_radius_m": 4.0, "yaw_relax_length_m": 0.6},
    "diving": {"max_elevator_rad": 0.35, "pitch_per_elevator": 0.9, "pitch_relax_length_m": 0.8,
               "pitch_restoring_rad_s2": 1.2, "buoyancy_rise_mps": 0.02, "max_pitch_rad": 0.6},
    "roll": {"natural_period_s": 1.2, "damping_ratio": 0.35, "heel_per_turn_s": 0.25,
             "torque_roll_deg": 1.0},
    "disturbance": {"yaw_accel_rad_s2": 0.02, "pitch_accel_rad_s2": 0.01, "roll_accel_rad_s2": 0.05},
    "magnetic": {"hard_iron_nt": [-1200.0, -250.0, 350.0], "hard_iron_spread_nt": 150.0,
                 "soft_iron": [[1.012, 0.004, 0.003], [0.003, 0.992, -0.002], [0.002, -0.001, 1.006]],
                 "soft_iron_spread": 0.002, "misalignment_max_deg": 0.8, "scale_error_max": 0.005,
                 "motor_nt_per_krpm": [25.0, -8.0, 12.0], "motor_ripple_nt": 30.0},
}

SHIP_MODEL_DEFAULTS: dict[str, Any] = {
    "ship": {"name": "", "length_m": 60.0, "beam_m": 10.0, "draft_m": 3.0},
    "dipoles": {"x_m": [], "z_m": 1.5, "permanent_am2": [], "induced_am2_per_ut": [[]]},
}


def _merge(base: dict, over: dict, path: object, prefix: str = "") -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        where = f"{prefix}{key}"
        if key not in base:
            raise UserError("unknown key", path=path, key=where)
        if isinstance(base[key], dict) and base[key]:
            if not isinstance(value, dict):
                raise UserError("must be a table", path=path, key=where)
            out[key] = _merge(base[key], value, path, where + ".")
        else:
            ref = base[key]
            if isinstance(ref, (int, float)) and not isinstance(ref, bool):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise UserError(f"'{value}' is not a number", path=path, key=where)
                value = float(value)
            elif isinstance(ref, str) and not isinstance(value, str):
                raise UserError(f"'{value}' is not text", path=path, key=where)
            elif isinstance(ref, list) and not isinstance(value, list):
                raise UserError(f"'{value}' is not a list", path=path, key=where)
            out[key] = value
    return out


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise UserError(f"cannot read file: {exc.strerror or exc}", path=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"invalid TOML: {exc}", path=path) from None


def _resolve(name_or_path: str | Path | None, folder: str) -> Path | None:
    if name_or_path is None:
        return None
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return MISSIONS / folder / f"{name_or_path}.toml"


def merge_config(defaults: dict, over: dict | None, path: object = "<config>") -> dict:
    return _merge(defaults, over or {}, path)


def load_sim_config(path: str | Path | None = None, overrides: dict | None = None) -> dict:
    """World/sensor settings: defaults, then the file, then `overrides` (a nested dict)."""
    cfg = copy.deepcopy(SIM_DEFAULTS)
    if path is not None:
        cfg = _merge(cfg, read_toml(path), path)
    cfg = _merge(cfg, overrides or {}, "<overrides>")
    _check_sim(cfg)
    return cfg


def _check_sim(cfg: dict) -> None:
    for stream in ("compass", "attitude", "depth", "speed", "imu", "gps", "magnetometer"):
        if cfg[stream]["rate_hz"] <= 0:
            raise UserError("must be > 0", key=f"{stream}.rate_hz")
    if cfg["ranging"]["mode"] not in ("round_trip", "one_way", "off"):
        raise UserError("must be 'round_trip', 'one_way' or 'off'", key="ranging.mode")
    if cfg["world"]["dt_s"] <= 0 or cfg["world"]["dt_s"] > 0.2:
        raise UserError("must be in (0, 0.2] s", key="world.dt_s")
    for i, b in enumerate(cfg["ranging"]["beacons"]):
        for k in ("id", "north_m", "east_m", "depth_m"):
            if k not in b:
                raise UserError("missing", key=f"ranging.beacons[{i}].{k}")
    for i, p in enumerate(cfg["pilings"]):
        for k in ("north_m", "east_m"):
            if k not in p:
                raise UserError("missing", key=f"pilings[{i}].{k}")


def load_vehicle_params(name_or_path: str | Path | None = "auv") -> dict:
    p = _resolve(name_or_path, "vehicles")
    over = read_toml(p) if p is not None and p.exists() else {}
    if p is not None and not p.exists() and str(name_or_path) != "auv":
        raise UserError("no such vehicle model file", path=p)
    return _merge(VEHICLE_DEFAULTS, over, p or "<defaults>")


def load_ship_model(name_or_path: str | Path | None = "generic_60m") -> dict:
    p = _resolve(name_or_path, "ships")
    if p is None or not p.exists():
        raise UserError("no such ship magnetic model file", path=p)
    doc = _merge(SHIP_MODEL_DEFAULTS, read_toml(p), p)
    d = doc["dipoles"]
    n = len(d["x_m"])
    if n == 0:
        raise UserError("needs at least one dipole", path=p, key="dipoles.x_m")
    if len(d["permanent_am2"]) != n or len(d["induced_am2_per_ut"]) != n:
        raise UserError(f"needs {n} rows (one per dipole in x_m)", path=p, key="dipoles.permanent_am2")
    for i, row in enumerate(d["permanent_am2"] + d["induced_am2_per_ut"]):
        if len(row) != 3:
            raise UserError("each row must be [x, y, z]", path=p, key=f"dipoles[{i % n}]")
    return doc
