"""Outlier tests for the navigation filters: Mahalanobis gates on a scalar innovation.

Acoustic multipath only ever makes a range too long (the reflected path is longer than the
direct one), so ranges get a one-sided test: a tight gate on the long side, a loose one on
the short side. When the filter is unsure of its position along the line of sight (poor
geometry, a long dead-reckoning gap) the innovation covariance is large and a multipath reply
several metres long would pass an ordinary gate and drag the estimate along the unobserved
direction; so the long-side test caps the state's share of the covariance. A vehicle that really
is that far off is recovered by replies on the short side, by other transponders, and by
re-acquisition after consecutive rejections that agree with each other.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class Gate(NamedTuple):
    accepted: bool
    distance: float      # normalised innovation y / sqrt(S) (signed)
    reason: str          # "" when accepted, else "long", "short"
    innovation: float = 0.0


def range_gate(innovation_m: float, state_var_m2: float, meas_var_m2: float, *,
               long_sigma: float = 3.0, short_sigma: float = 5.0,
               cap_state_std_m: float = 1.5) -> Gate:
    """One-sided Mahalanobis test of a range innovation (measured minus predicted).

    state_var_m2 is H P H' (the filter's own uncertainty along the line of sight).
    """
    s_full = state_var_m2 + meas_var_m2
    d = innovation_m / math.sqrt(s_full)
    if innovation_m > 0.0:
        s_cap = min(state_var_m2, cap_state_std_m * cap_state_std_m) + meas_var_m2
        if innovation_m > long_sigma * math.sqrt(s_cap):
            return Gate(False, d, "long", innovation_m)
    elif -d > short_sigma:
        return Gate(False, d, "short", innovation_m)
    return Gate(True, d, "", innovation_m)


def two_sided_gate(innovation: float, s: float, sigma: float = 4.0) -> Gate:
    """Ordinary chi-square test with one degree of freedom (compass, GPS components)."""
    d = innovation / math.sqrt(s)
    if abs(d) > sigma:
        return Gate(False, d, "long" if d > 0 else "short", innovation)
    return Gate(True, d, "", innovation)


def consistent(values: list[float], spread: float) -> bool:
    """True when rejected innovations agree with each other (a real offset, not multipath)."""
    return len(values) > 1 and max(values) - min(values) <= spread
