"""Euler attitude (roll, pitch, heading; ZYX) as rotation matrices, vectorised over samples."""

from __future__ import annotations

import numpy as np


def body_to_ned(roll_rad, pitch_rad, heading_rad) -> np.ndarray:
    """(..., 3, 3) rotations body -> NED, eq. 26's R_a, one per sample."""
    return body_to_ned_trig(roll_rad, pitch_rad, heading_rad)[0]


def body_to_ned_trig(roll_rad, pitch_rad, heading_rad) -> tuple[np.ndarray, tuple]:
    """`body_to_ned`, with the (sin, cos) of roll and pitch it computed on the way, (sin roll,
    cos roll, sin pitch, cos pitch): a caller needing them again (the simulated IMU's body
    rates) takes these rather than computing them twice."""
    phi, th, psi = (np.asarray(a, float) for a in (roll_rad, pitch_rad, heading_rad))
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    R = np.empty(np.broadcast(phi, th, psi).shape + (3, 3))
    R[..., 0, 0] = cp * ct
    R[..., 0, 1] = -sp * cf + cp * st * sf
    R[..., 0, 2] = sp * sf + cp * st * cf
    R[..., 1, 0] = sp * ct
    R[..., 1, 1] = cp * cf + sp * st * sf
    R[..., 1, 2] = -cp * sf + sp * st * cf
    R[..., 2, 0] = -st
    R[..., 2, 1] = ct * sf
    R[..., 2, 2] = ct * cf
    return R, (sf, cf, st, ct)
