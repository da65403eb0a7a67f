"""Water current: uniform, plus a slow tidal swing in time and an optional linear gradient."""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np


@dataclass(frozen=True, eq=False)
class Current:
    mean_ne: np.ndarray                # (2,) m/s
    tidal_amplitude_mps: float = 0.0
    tidal_period_s: float = 44712.0    # M2
    gradient: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))  # d(current)/d(north, east), 1/s
    phase: float = 0.0

    def at_fast(self, t: float, north: np.ndarray, east: np.ndarray):
        """(cn, ce) as floats when the field is uniform in space (the common case), else arrays."""
        if self.uniform:
            tide = self.tidal_amplitude_mps * math.sin(2 * math.pi * t / self.tidal_period_s + self.phase)
            return self._mean[0] + tide * self._dir[0], self._mean[1] + tide * self._dir[1]
        c = self.at(t, north, east)
        return c[0], c[1]

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean_ne, float)
        s = float(np.hypot(*mean))
        object.__setattr__(self, "_mean", (float(mean[0]), float(mean[1])))
        object.__setattr__(self, "_dir", (mean[0] / s, mean[1] / s) if s > 0 else (1.0, 0.0))
        object.__setattr__(self, "uniform", not np.any(np.asarray(self.gradient)))

    def at(self, t: float, north: np.ndarray, east: np.ndarray) -> np.ndarray:
        """(2, N) current (north, east) at time t and positions."""
        mean = np.asarray(self.mean_ne, float)
        s = np.hypot(*mean)
        direction = mean / s if s > 0 else np.array([1.0, 0.0])
        tide = self.tidal_amplitude_mps * np.sin(2 * np.pi * t / self.tidal_period_s + self.phase)
        c = (mean + tide * direction)[:, None] + self.gradient @ np.vstack([north, east])
        return c

    @classmethod
    def from_config(cls, w: dict, rng: np.random.Generator) -> "Current":
        return cls(np.asarray(w["current_ne_mps"], float), float(w["tidal_amplitude_mps"]),
                   float(w["tidal_period_s"]), np.asarray(w["gradient_per_s"], float),
                   float(rng.uniform(0, 2 * np.pi)))
