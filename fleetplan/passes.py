"""Find the passes: straight, steady legs of the ship's track at the requested headings.

The track is resampled on a 1 s grid; a sample is *steady* when the ship is under way and its
heading, smoothed over 15 s, turns slower than `MAX_TURN_DEG_S`. A leg at heading H is a
maximal run of steady samples within `heading_tolerance_deg` of H. A pass needs a leg that
holds the ship for the whole run-in, measurement and run-out (their durations depend on the
ship's speed on that leg, so the caller gives them as a function of it). The gate (the time
the ship's reference point is over the formation centre) is the leg's closest point to the
range centre when one is given, else the middle of the leg.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fleetplan.errors import UserError
from fleetplan.track import LocalTrack

RESAMPLE_S = 1.0
SMOOTH_S = 15.0
MAX_TURN_DEG_S = 0.6     # a ship holding a course; turning ships run 1-3 deg/s
MIN_SPEED_MPS = 0.3      # under way
MIN_LEG_S = 30.0         # shorter steady stretches are not legs
MAX_SAMPLES = 200_000


@dataclass(frozen=True)
class Leg:
    t0: float
    t1: float
    heading_deg: float       # circular mean of the ship's heading over the leg
    speed_mps: float         # mean speed over ground

    @property
    def duration_s(self) -> float:
        return self.t1 - self.t0


@dataclass(frozen=True)
class PassWindow:
    """A pass found on the track: the leg, the gate, and the ship-time window it needs."""

    requested_heading_deg: float
    leg: Leg
    t_gate: float
    t_start: float           # run-in starts
    t_end: float             # run-out ends
    centre_miss_m: float | None  # closest approach of the ship to the range centre on this leg


def _resample(track: LocalTrack) -> dict[str, np.ndarray]:
    t0, t1 = float(track.t[0]), float(track.t[-1])
    dt = max(RESAMPLE_S, (t1 - t0) / MAX_SAMPLES)   # days-long routes: coarser, not slower
    t = np.arange(t0, t1 + 1e-9, dt)
    n, e, h = track.at(t)
    h_un = np.unwrap(np.radians(h))
    k = max(1, int(round(SMOOTH_S / dt)))
    if len(t) > k:
        kernel = np.ones(k) / k
        pad = np.pad(h_un, (k // 2, k - 1 - k // 2), mode="edge")
        h_smooth = np.convolve(pad, kernel, mode="valid")
    else:
        h_smooth = h_un
    rate = np.degrees(np.gradient(h_smooth, t)) if len(t) > 1 else np.zeros_like(t)
    vn = np.gradient(n, t) if len(t) > 1 else np.zeros_like(t)
    ve = np.gradient(e, t) if len(t) > 1 else np.zeros_like(t)
    # speed over 5 s so a single jittery fix does not stop the ship
    k5 = 5
    sp = np.hypot(vn, ve)
    if len(sp) > k5:
        sp = np.convolve(np.pad(sp, (2, 2), mode="edge"), np.ones(k5) / k5, mode="valid")
    return {"t": t, "n": n, "e": e, "h": h, "rate": rate, "speed": sp, "dt": dt}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[i0, i1] inclusive index ranges where mask is true."""
    if not len(mask):
        return []
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _circ_mean_deg(h_deg: np.ndarray) -> float:
    r = np.radians(h_deg)
    return float(np.mod(np.degrees(np.arctan2(np.sin(r).mean(), np.cos(r).mean())), 360.0))


def _ang_diff_deg(a, b):
    return (np.asarray(a) - b + 180.0) % 360.0 - 180.0


def steady(rs: dict[str, np.ndarray]) -> np.ndarray:
    return (np.abs(rs["rate"]) <= MAX_TURN_DEG_S) & (rs["speed"] >= MIN_SPEED_MPS)


def legs_at(rs: dict[str, np.ndarray], heading_deg: float, tolerance_deg: float) -> list[Leg]:
    mask = steady(rs) & (np.abs(_ang_diff_deg(rs["h"], heading_deg)) <= tolerance_deg)
    out = []
    for i0, i1 in _runs(mask):
        if rs["t"][i1] - rs["t"][i0] < MIN_LEG_S:
            continue
        sl = slice(i0, i1 + 1)
        out.append(Leg(float(rs["t"][i0]), float(rs["t"][i1]), _circ_mean_deg(rs["h"][sl]),
                       float(np.mean(rs["speed"][sl]))))
    return out


def track_legs(track: LocalTrack, tolerance_deg: float) -> list[Leg]:
    """Every steady leg of the track at least MIN_LEG_S long, whatever its heading.

    A steady run is split where the heading drifts more than `tolerance_deg` from where the
    leg began, so a slow turn is not reported as one leg.
    """
    rs = _resample(track)
    out: list[Leg] = []
    for i0, i1 in _runs(steady(rs)):
        start = i0
        while start <= i1:
            dev = np.abs(_ang_diff_deg(rs["h"][start:i1 + 1], rs["h"][start]))
            over = np.flatnonzero(dev > tolerance_deg)
            end = start + (int(over[0]) - 1 if len(over) else i1 - start)
            end = max(end, start)
            if rs["t"][end] - rs["t"][start] >= MIN_LEG_S:
                sl = slice(start, end + 1)
                out.append(Leg(float(rs["t"][start]), float(rs["t"][end]), _circ_mean_deg(rs["h"][sl]),
                               float(np.mean(rs["speed"][sl]))))
            start = end + 1
    return out


def describe_headings(legs: Sequence[Leg]) -> str:
    """'12°, 90°, 181° (2 legs)' — the distinct headings the track holds, merged within 5°."""
    groups: list[list[Leg]] = []
    for leg in sorted(legs, key=lambda l: l.heading_deg):
        for g in groups:
            if abs(_ang_diff_deg(leg.heading_deg, g[0].heading_deg)) <= 5.0:
                g.append(leg)
                break
        else:
            groups.append([leg])
    parts = []
    for g in groups:
        h = _circ_mean_deg(np.array([l.heading_deg for l in g]))
        longest = max(l.duration_s for l in g)
        parts.append(f"{round(h) % 360:.0f}° ({len(g)} leg{'s' if len(g) > 1 else ''}, longest {longest:.0f} s)")
    return ", ".join(parts) if parts else "none (no steady straight leg of 30 s or more)"


def find_passes(track: LocalTrack, headings_deg: Sequence[float], tolerance_deg: float,
                need_s: Callable[[float], tuple[float, float]], *,
                centre_ne: tuple[float, float] | None = None,
                centre_max_miss_m: float = np.inf, min_gap_s: float = 0.0,
                path=None) -> list[PassWindow]:
    """One PassWindow per requested heading, in time order.

    `need_s(ship_speed_mps)` gives (seconds before the gate, seconds after it) that the ship
    must hold its leg. Each heading takes the earliest leg that fits and does not overlap a
    pass already taken (with `min_gap_s` between them); a heading with no such leg is a
    UserError naming the headings the track does hold.
    """
    rs = _resample(track)
    taken: list[PassWindow] = []
    for h_req in headings_deg:
        legs = legs_at(rs, h_req, tolerance_deg)
        found = None
        short: list[str] = []     # why each leg at this heading would not do
        n_taken = n_missed = 0
        for leg in legs:
            before, after = need_s(max(leg.speed_mps, MIN_SPEED_MPS))
            i0 = int(round((leg.t0 - rs["t"][0]) / rs["dt"]))
            i1 = int(round((leg.t1 - rs["t"][0]) / rs["dt"]))
            sl = slice(i0, i1 + 1)
            miss = None
            span = f"the leg at {leg.heading_deg:.0f}° (t={leg.t0:.0f}-{leg.t1:.0f} s)"
            if centre_ne is not None:
                d = np.hypot(rs["n"][sl] - centre_ne[0], rs["e"][sl] - centre_ne[1])
                k = int(np.argmin(d))
                miss = float(d[k])
                if miss > centre_max_miss_m:
                    n_missed += 1
                    continue
                t_gate = float(rs["t"][i0 + k])
                # the closest point is fixed; the leg must hold the ship either side of it
                if t_gate - before < leg.t0 - 1e-6 or t_gate + after > leg.t1 + 1e-6:
                    short.append(
                        f"{span} is too short: from its closest point to the range centre it holds "
                        f"the ship {t_gate - leg.t0:.0f} s before and {leg.t1 - t_gate:.0f} s after, "
                        f"but run-in and measurement need {before:.0f} s before and measurement "
                        f"and run-out {after:.0f} s after at the ship's {leg.speed_mps:.1f} m/s")
                    continue
            else:
                if leg.duration_s + 1e-6 < before + after:
                    short.append(f"{span} is too short: it lasts {leg.duration_s:.0f} s but run-in, "
                                 f"measurement and run-out need {before + after:.0f} s at the "
                                 f"ship's {leg.speed_mps:.1f} m/s")
                    continue
                # the leg's middle, unless that would push the window off the leg
                t_gate = float(np.clip(0.5 * (leg.t0 + leg.t1), leg.t0 + before, leg.t1 - after))
            window = (t_gate - before, t_gate + after)
            if any(window[0] < p.t_end + min_gap_s and p.t_start < window[1] + min_gap_s for p in taken):
                n_taken += 1
                continue
            found = PassWindow(float(h_req), leg, t_gate, window[0], window[1], miss)
            break
        if found is None:
            held = f"the track holds legs at {describe_headings(track_legs(track, tolerance_deg))}"
            if short:
                why = short[0]
            elif n_taken:
                why = (f"its leg{'s' if n_taken > 1 else ''} at that heading "
                       f"{'are' if n_taken > 1 else 'is'} already used by another pass"
                       + (f" or too close to one in time" if min_gap_s > 0 else ""))
            elif n_missed:
                why = (f"the track's legs at that heading miss the range centre by more than "
                       f"{centre_max_miss_m:.0f} m ([survey] centre)")
            else:
                why = None
            raise UserError(f"no pass at heading {h_req:g}°: " + (f"{why}; {held}" if why else held),
                            path=path)
        taken.append(found)
    return sorted(taken, key=lambda p: p.t_gate)
