"""Clocks components are given, so dry runs are deterministic and faster than real time."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds since the plan's epoch."""


class WallClock:
    """Live: seconds since the plan epoch by the system clock (UNIX time of epoch given)."""

    def __init__(self, epoch_unix_s: float) -> None:
        self.epoch_unix_s = epoch_unix_s

    def now(self) -> float:
        return time.time() - self.epoch_unix_s


class SimClock:
    """Dry runs: advanced explicitly by whoever owns the simulated world."""

    def __init__(self, t0: float = 0.0) -> None:
        self.t = float(t0)

    def now(self) -> float:
        return self.t

    def advance_to(self, t: float) -> None:
        if t < self.t:
            raise ValueError(f"sim clock cannot go back from {self.t} to {t}")
        self.t = float(t)
