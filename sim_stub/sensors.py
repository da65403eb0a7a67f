"""Vehicle sensors with the errors real ones have, at the paper's rates (sec. III-A).

Each function maps true states sampled at the sensor's times (arrays over samples) to the
columns of its vehicle-log stream. Per-vehicle constant errors (biases, scale factors) are drawn
once per vehicle from the world seed; noise comes from the stream's own Generator.
- compass: MAGNETIC heading from the local horizontal field (Earth + ship + pilings), so it
  swings near steel, plus a bias, a residual one-cycle deviation (compensation is never
  perfect) and noise (+-0.5 deg when compensated);
- attitude: roll and pitch as MEMS accelerometers derive them from specific force, so
  turns and accelerations leak into them, plus bias and noise;
- depth: pressure depth, +-0.0879 m;
- speed: rpm through the vehicle's linear fit, whose slope is off by a scale error;
- imu: specific force and body rates, biases, the paper's 0.0006 deg/s and 50 ug noise, and the
  Earth's rotation, which a gyro that good does see;
- gps: only at the surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_stub.vehicle import G

try:   # np.einsum without its dispatch and argument wrapper (what it calls when optimize is off)
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - another numpy layout
    _einsum = np.einsum

EARTH_RATE = 7.2921159e-5   # rad/s
GRAVITY_NED = np.array([0.0, 0.0, G])   # made once, not at every block (read only)
GRAVITY_NED.flags.writeable = False
_EARTH_RATE_NED: dict = {}   # latitude (rad) -> the Earth's rotation in NED, rad/s (the same every IMU block)


@dataclass(frozen=True, eq=False)
class VehicleErrors:
    compass_bias: np.ndarray     # (N,) rad
    compass_dev: np.ndarray      # (N,2) rad, one-cycle deviation coefficients
    roll_bias: np.ndarray
    pitch_bias: np.ndarray
    depth_bias: np.ndarray
    speed_scale: np.ndarray
    speed_offset: np.ndarray
    gyro_bias: np.ndarray        # (N,3) rad/s
    accel_bias: np.ndarray       # (N,3) m/s^2

    @classmethod
    def draw(cls, n: int, cfg: dict, rng: np.random.Generator) -> "VehicleErrors":
        c, a, d, s, i = cfg["compass"], cfg["attitude"], cfg["depth"], cfg["speed"], cfg["imu"]
        return cls(
            compass_bias=np.radians(rng.normal(0, c["bias_sigma_deg"], n)),
            compass_dev=np.radians(c["deviation_deg"]) * rng.uniform(-1, 1, (n, 2)) / np.sqrt(2),
            roll_bias=np.radians(rng.normal(0, a["bias_sigma_deg"], n)),
            pitch_bias=np.radians(rng.normal(0, a["bias_sigma_deg"], n)),
            depth_bias=rng.normal(0, d["bias_sigma_m"], n),
            speed_scale=1.0 + rng.normal(0, s["scale_sigma"], n),
            speed_offset=rng.normal(0, s["offset_sigma_mps"], n),
            gyro_bias=np.radians(rng.normal(0, i["gyro_bias_sigma_dps"], (n, 3))),
            accel_bias=rng.normal(0, i["accel_bias_sigma_ug"] * 1e-6 * G, (n, 3)))


def compass_deg(yaw, b_local_ned, vi, err: VehicleErrors, noise_deg, rng) -> np.ndarray:
    local_decl = np.arctan2(b_local_ned[:, 1], b_local_ned[:, 0])
    dev = err.compass_dev[vi]
    h = (yaw - local_decl + err.compass_bias[vi] + dev[:, 0] * np.sin(yaw) + dev[:, 1] * np.cos(yaw)
         + np.radians(noise_deg) * rng.standard_normal(len(yaw)))
    return np.mod(np.degrees(h), 360.0)


def specific_force(acc_ned: np.ndarray, r_b2n: np.ndarray) -> np.ndarray:
    """(M,3) body specific force: what accelerometers measure (gravity as an upward push)."""
    f_ned = acc_ned - GRAVITY_NED
    return _einsum("mji,mj->mi", r_b2n, f_ned)


def attitude_deg(f_body, vi, err: VehicleErrors, noise_deg, rng):
    roll = np.arctan2(-f_body[:, 1], -f_body[:, 2])
    pitch = np.arctan2(f_body[:, 0], np.hypot(f_body[:, 1], f_body[:, 2]))
    sd = np.radians(noise_deg)
    roll = roll + err.roll_bias[vi] + sd * rng.standard_normal(len(roll))
    pitch = pitch + err.pitch_bias[vi] + sd * rng.standard_normal(len(pitch))
    return np.degrees(roll), np.degrees(pitch)


def depth_m(depth, vi, err: VehicleErrors, noise_m, rng):
    return depth + err.depth_bias[vi] + noise_m * rng.standard_normal(len(depth))


def speed_mps(rpm, vi, err: VehicleErrors, speed_per_rpm, noise_mps, rng):
    s = rpm * speed_per_rpm * err.speed_scale[vi] + err.speed_offset[vi]
    return s + noise_mps * rng.standard_normal(len(rpm))


def imu(f_body, rates_body, r_b2n, lat_rad, vi, err: VehicleErrors, cfg: dict, rng):
    m = len(f_body)
    earth = _EARTH_RATE_NED.get(lat_rad)
    if earth is None:
        earth = _EARTH_RATE_NED[lat_rad] = EARTH_RATE * np.array([np.cos(lat_rad), 0.0, -np.sin(lat_rad)])
        earth.flags.writeable = False
    w = rates_body + _einsum("mji,j->mi", r_b2n, earth) + err.gyro_bias[vi]
    w = w + np.radians(cfg["gyro_noise_dps"]) * rng.standard_normal((m, 3))
    a = f_body + err.accel_bias[vi] + cfg["accel_noise_ug"] * 1e-6 * G * rng.standard_normal((m, 3))
    return a, w
