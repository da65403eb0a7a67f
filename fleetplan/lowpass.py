"""The paper's magnetometer lowpass (section V.A): fifth-order Chebyshev type II, 5 Hz, non-causal.

What "a cutoff attenuation of 1 dB and a cutoff frequency of 5 Hz" can mean for a type II filter:
a type II is flat in its passband and has equiripple *stopband*; scipy's `cheby2(N, rs, Wn)` takes
the stopband attenuation `rs` and the frequency `Wn` where the gain first falls to `-rs`. Taking
rs = 1 dB literally would give a filter that removes almost nothing above 5 Hz, so we read the
paper as specifying the corner: the response is 1 dB down at 5 Hz. We keep a real stopband
(rs = 40 dB, i.e. 1 % amplitude leakage of 12.5 Hz-class vibration) and place the stopband edge
so that the *zero-phase* (forward-backward, squared-magnitude) response is exactly -1 dB at
5 Hz: each pass is -0.5 dB there. The ship's signature at survey depth is well below 1 Hz, so
this corner never touches it.

Recordings have gaps: the filter runs segment by segment (a gap is a jump in `t` larger than
`gap_factor` times the median sample interval) so nothing rings across one. Segments too short
for `sosfiltfilt`'s padding are kept unfiltered (padding shortened where possible). Saturated
samples (a component at or beyond the range, or a flat-lined stretch) are flagged and left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import optimize, signal

ORDER = 5
CORNER_HZ = 5.0
CORNER_DB = 1.0          # the paper's "cutoff attenuation", applied to the zero-phase response
STOPBAND_DB = 40.0
SATURATION_NT = 100_000.0  # the paper's required range (+-100,000 nT)


@dataclass(frozen=True)
class Segment:
    start: int   # index of the first sample
    stop: int    # one past the last


def segments(t: np.ndarray, gap_factor: float = 3.0, max_gap_s: float | None = None) -> list[Segment]:
    """Contiguous runs of samples: split where the step exceeds `gap_factor` x median step."""
    t = np.asarray(t, float)
    if t.size == 0:
        return []
    if t.size == 1:
        return [Segment(0, 1)]
    dt = np.diff(t)
    positive = dt[dt > 0]
    med = float(np.median(positive)) if positive.size else 1.0
    limit = gap_factor * med if max_gap_s is None else max_gap_s
    cuts = np.flatnonzero(dt > limit) + 1
    edges = np.concatenate([[0], cuts, [t.size]])
    return [Segment(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def gaps(t: np.ndarray, gap_factor: float = 3.0) -> list[tuple[float, float]]:
    """(t_before, t_after) of each recording gap."""
    segs = segments(t, gap_factor)
    t = np.asarray(t, float)
    return [(float(t[a.stop - 1]), float(t[b.start])) for a, b in zip(segs[:-1], segs[1:])]


@lru_cache(maxsize=64)
def design(fs_hz: float, corner_hz: float = CORNER_HZ, order: int = ORDER,
           corner_db: float = CORNER_DB, stopband_db: float = STOPBAND_DB) -> np.ndarray | None:
    """Second-order sections of the lowpass, or None when the corner is at or above Nyquist."""
    nyq = fs_hz / 2.0
    if corner_hz >= 0.95 * nyq:
        return None
    target = -corner_db / 2.0  # per pass; sosfiltfilt squares the magnitude

    def gain_db(ws_hz: float) -> float:
        sos = signal.cheby2(order, stopband_db, ws_hz, btype="low", output="sos", fs=fs_hz)
        _, h = signal.sosfreqz(sos, worN=[corner_hz], fs=fs_hz)
        return 20 * np.log10(max(abs(h[0]), 1e-300)) - target

    lo, hi = corner_hz * 1.0001, 0.999 * nyq
    if gain_db(hi) < 0:  # even the widest filter is more than 0.5 dB down: use the widest
        ws = hi
    else:
        ws = optimize.brentq(gain_db, lo, hi, xtol=1e-6)
    return signal.cheby2(order, stopband_db, ws, btype="low", output="sos", fs=fs_hz)


def saturated(b: np.ndarray, limit_nT: float = SATURATION_NT, flat_samples: int = 8) -> np.ndarray:
    """Mask of samples to leave out: a component at/beyond the range, or flat-lined.

    Flat-lining: a component repeating exactly for `flat_samples` or more consecutive samples
    (a stuck ADC or a clipped channel); real fluxgate noise never repeats that long.
    """
    b = np.asarray(b, float)
    b = b[:, None] if b.ndim == 1 else b
    bad = np.any(np.abs(b) >= limit_nT, axis=1)
    n = b.shape[0]
    if n >= flat_samples:
        same = np.zeros((n, b.shape[1]), bool)
        same[1:] = b[1:] == b[:-1]
        for j in range(b.shape[1]):
            run_start = np.flatnonzero(np.diff(np.concatenate([[0], same[:, j].astype(int)])) == 1)
            run_end = np.flatnonzero(np.diff(np.concatenate([same[:, j].astype(int), [0]])) == -1)
            for a, e in zip(run_start, run_end):
                # samples a-1 .. e share one value
                if e - a + 2 >= flat_samples:
                    bad[max(a - 1, 0):e + 1] = True
    return bad


def lowpass(t: np.ndarray, x: np.ndarray, *, corner_hz: float = CORNER_HZ, gap_factor: float = 3.0,
            exclude: np.ndarray | None = None) -> np.ndarray:
    """Zero-phase lowpass of `x` (n, or n x k) sampled at `t`, segment by segment.

    `exclude` marks samples (e.g. saturated) that are left out: they split segments like a gap
    and come back as NaN. Samples rate is taken per segment from its median step.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    one_d = x.ndim == 1
    x2 = x[:, None] if one_d else x
    out = np.full_like(x2, np.nan)
    keep = np.ones(t.size, bool) if exclude is None else ~np.asarray(exclude, bool)
    idx = np.flatnonzero(keep)
    if idx.size:
        tk = t[idx]
        # an excluded run is a gap too: split where kept indices jump
        jumps = np.flatnonzero(np.diff(idx) > 1) + 1
        bounds = np.concatenate([[0], jumps, [idx.size]])
        for a0, b0 in zip(bounds[:-1], bounds[1:]):
            for seg in segments(tk[a0:b0], gap_factor):
                sel = idx[a0 + seg.start:a0 + seg.stop]
                out[sel] = _filter_segment(t[sel], x2[sel], corner_hz)
    return out[:, 0] if one_d else out


def _filter_segment(t: np.ndarray, x: np.ndarray, corner_hz: float) -> np.ndarray:
    n = t.size
    if n < 4:
        return x.copy()
    fs = 1.0 / float(np.median(np.diff(t)))
    sos = design(round(fs, 6), corner_hz)
    if sos is None:
        return x.copy()
    # sosfiltfilt's default pad is 3 * (2 * n_sections + 1 - ...) samples; shorten it on short
    # segments rather than refuse them, and leave very short ones as they are.
    default_pad = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    padlen = min(default_pad, n - 1)
    if n < 2 * len(sos) + 2:
        return x.copy()
    return signal.sosfiltfilt(sos, x, axis=0, padlen=padlen, padtype="odd")


def smooth_positions(t: np.ndarray, x: np.ndarray, window_s: float = 30.0, order: int = 2,
                     gap_s: float = 5.0) -> np.ndarray:
    """Local polynomial (Savitzky-Golay) smoothing of a reported track, segment by segment.

    For positions reported with GPS noise (a ship's reference point, a ship-borne transponder):
    a quadratic over `window_s` follows a turning ship and averages the noise down by ~sqrt of
    the samples in the window. Segments shorter than the window get one polynomial fit.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    out = x.copy()
    if t.size < order + 2:
        return out
    for seg in segments(t, max_gap_s=gap_s):
        ts, xs = t[seg.start:seg.stop], x[seg.start:seg.stop]
        n = ts.size
        if n < order + 2:
            continue
        step = float(np.median(np.diff(ts)))
        win = int(round(window_s / max(step, 1e-9))) | 1
        regular = np.allclose(np.diff(ts), step, rtol=0.05, atol=1e-6)
        if n >= win >= order + 2 and regular:
            out[seg.start:seg.stop] = signal.savgol_filter(xs, win, order, axis=0, mode="interp")
        else:
            # irregular or short: a local fit around each sample (n is small here or rare)
            half = window_s / 2
            res = np.empty_like(xs)
            for i in range(n):
                sel = np.abs(ts - ts[i]) <= half
                if sel.sum() < order + 2:
                    res[i] = xs[i]
                    continue
                c = np.polyfit(ts[sel] - ts[i], xs[sel], order)
                res[i] = c[-1]
            out[seg.start:seg.stop] = res
    return out
