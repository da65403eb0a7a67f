"""One vehicle's transit as an optimal control problem: a unicycle flown by multiple shooting.

State (north, east, heading), controls (speed v, turn rate r) held over each of N intervals
of a fixed duration, integrated with RK4 (`expand=True` makes the whole NLP one SX graph).
Bounds: v in [min, max]; |r| <= v / turn_radius (the tightest turn at that speed). The vehicle
leaves a pose and must be at another pose, at a given speed, exactly at the end: "arrive on
the lane, on heading, at speed, on time". Keep-out zones and the operating area enter as
linear constraints: for every node, the half-plane of the polygon edge that best separates the
initial guess from the zone (the zone must be convex: split a concave one first, e.g.
`shapely.constrained_delaunay_triangles`), and every edge of a convex operating area.
Objective: energy, sum of (P_hotel + k v^3) dt, plus a small price on turn rate for smooth paths.

The NLP is built once per (N, number of half-planes) and kept as a `casadi.Function`
(`Opti.to_function`), so re-solving for new end points, times or zones reuses it; interior
point solvers gain little from warm starts, so the initial guess is the given path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from fleetplan.errors import UserError
from fleetplan.spec import FleetSection

SMOOTH_W = 1e-2      # J per (rad/s)^2 s: small next to the energy, enough to damp chattering


@dataclass(frozen=True)
class TransitResult:
    t: np.ndarray            # (N + 1,) s from the start
    north: np.ndarray
    east: np.ndarray
    heading_rad: np.ndarray
    speed: np.ndarray        # (N,) on each interval
    turn_rate: np.ndarray    # (N,) rad/s
    energy_j: float
    status: str
    success: bool
    solve_s: float


def _rk4(x, u, dt):
    def f(x, u):
        return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@lru_cache(maxsize=32)
def _solver(n: int, n_planes: int, vmin: float, vmax: float, radius_m: float,
            hotel_w: float, drag_k: float) -> ca.Function:
    opti = ca.Opti()
    X = opti.variable(3, n + 1)
    U = opti.variable(2, n)
    x0, x1 = opti.parameter(3), opti.parameter(3)
    T, v_end = opti.parameter(), opti.parameter()
    A = opti.parameter(max(n_planes, 1), 2 * (n + 1))   # row j, node k: a_jk in columns 2k, 2k+1
    b = opti.parameter(max(n_planes, 1), n + 1)
    dt = T / n
    for k in range(n):
        opti.subject_to(X[:, k + 1] == _rk4(X[:, k], U[:, k], dt))
    opti.subject_to(X[:, 0] == x0)
    opti.subject_to(X[0:2, n] == x1[0:2])
    opti.subject_to(ca.cos(X[2, n]) == ca.cos(x1[2]))
    opti.subject_to(ca.sin(X[2, n]) == ca.sin(x1[2]))
    opti.subject_to(U[0, n - 1] == v_end)
    opti.subject_to(opti.bounded(vmin, U[0, :], vmax))
    opti.subject_to(opti.bounded(-U[0, :] / radius_m, U[1, :], U[0, :] / radius_m))
    if n_planes:
        for k in range(n + 1):
            opti.subject_to(A[:, 2 * k] * X[0, k] + A[:, 2 * k + 1] * X[1, k] >= b[:, k])
    energy = ca.sum2(hotel_w + drag_k * U[0, :] ** 3) * dt
    opti.minimize((energy + SMOOTH_W * ca.sum2(U[1, :] ** 2) * dt) / (hotel_w * T + 1.0))
    opti.solver("ipopt", {"expand": True, "print_time": False, "error_on_fail": False},
                {"print_level": 0, "sb": "yes", "max_iter": 400, "tol": 1e-8})
    return opti.to_function("transit", [x0, x1, T, v_end, A, b, X, U], [X, U, energy],
                            ["x0", "x1", "T", "v_end", "A", "b", "X_init", "U_init"], ["X", "U", "E"])


def _half_planes(zone, guess_ne: np.ndarray, margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per node, the edge of convex `zone` the guess point is most outside of: a . p >= b."""
    ring = np.array(zone.exterior.coords)[:-1]
    if zone.exterior.is_ccw:
        ring = ring[::-1]
    # (north, east) coordinates with a clockwise ring in (x=north, y=east) have outward normals
    # to the left of each edge direction
    d = np.roll(ring, -1, axis=0) - ring
    normal = np.column_stack([-d[:, 1], d[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    centre = ring.mean(axis=0)
    # orient outward whatever the ring's winding
    flip = np.sum(normal * (ring - centre), axis=1) < 0
    normal[flip] *= -1
    off = np.sum(normal * ring, axis=1)
    a, bb = [], []
    for p in guess_ne:
        j = int(np.argmax(normal @ p - off))
        a.append(normal[j])
        bb.append(off[j] + margin_m)
    return np.array(a), np.array(bb)


def _with_neighbours(a: np.ndarray, b: np.ndarray):
    """The half-planes chosen at each node, and those of its neighbours: a straight piece
    between two nodes then lies in both nodes' half-planes, whose intersection is outside the
    convex zone, so it cannot cut a corner of the zone between nodes."""
    prev = (np.vstack([a[:1], a[:-1]]), np.concatenate([b[:1], b[:-1]]))
    nxt = (np.vstack([a[1:], a[-1:]]), np.concatenate([b[1:], b[-1:]]))
    return [(a, b), prev, nxt]


def plan_transit(start: tuple[float, float, float], end: tuple[float, float, float], duration_s: float,
                 fleet: FleetSection, *, v_end: float | None = None, guess: np.ndarray | None = None,
                 keep_out=(), area=None, n_intervals: int = 40, margin_m: float = 0.5) -> TransitResult:
    """Least-energy transit from pose `start` to pose `end` (north, east, heading_rad) in `duration_s`.

    `guess` is an (M, 2) polyline to start from (default: the straight line); `keep_out` convex
    shapely polygons and a convex `area` in (north, east). Raises `UserError` when the time is
    too short for the straight line at top speed.
    """
    vmin, cruise, vmax = fleet.speed_mps
    v_end = float(np.clip(cruise if v_end is None else v_end, vmin, vmax))
    if math.hypot(end[0] - start[0], end[1] - start[1]) > vmax * duration_s:
        raise UserError(f"a transit of {math.hypot(end[0] - start[0], end[1] - start[1]):.0f} m cannot be "
                        f"flown in {duration_s:.0f} s at {vmax:g} m/s", key="fleet.speed_mps")
    n = int(n_intervals)
    if guess is None:
        guess = np.array([start[:2], end[:2]], float)
    seg = np.hypot(*np.diff(guess, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    si = np.linspace(0.0, s[-1], n + 1)
    gn, ge = np.interp(si, s, guess[:, 0]), np.interp(si, s, guess[:, 1])
    gh = np.unwrap(np.arctan2(np.gradient(ge), np.gradient(gn))) if s[-1] > 0 else np.full(n + 1, start[2])
    gh[0] = start[2]
    X0 = np.vstack([gn, ge, gh])
    v0 = np.clip(s[-1] / duration_s, vmin, vmax)
    U0 = np.vstack([np.full(n, v0), np.clip(np.diff(gh) / (duration_s / n), -v0 / fleet.turn_radius_m,
                                            v0 / fleet.turn_radius_m)])
    planes_a, planes_b = [], []
    for z in keep_out:
        for a, b in _with_neighbours(*_half_planes(z, X0[:2].T, margin_m)):
            planes_a.append(a)
            planes_b.append(b)
    if area is not None:
        ring = np.array(area.exterior.coords)[:-1]
        centre = ring.mean(axis=0)
        for p, q in zip(ring, np.roll(ring, -1, axis=0)):
            nrm = np.array([-(q - p)[1], (q - p)[0]])
            nrm /= np.linalg.norm(nrm)
            if nrm @ (centre - p) < 0:
                nrm = -nrm                     # inward
            planes_a.append(np.tile(nrm, (n + 1, 1)))
            planes_b.append(np.full(n + 1, nrm @ p + margin_m))
    k = len(planes_a)
    A = np.zeros((max(k, 1), 2 * (n + 1)))
    B = np.full((max(k, 1), n + 1), -1e9)
    for j, (a, b) in enumerate(zip(planes_a, planes_b)):
        A[j, 0::2], A[j, 1::2], B[j] = a[:, 0], a[:, 1], b
    F = _solver(n, k, float(vmin), float(vmax), float(fleet.turn_radius_m),
                float(fleet.hotel_power_w), float(fleet.drag_k))
    t0 = time.perf_counter()
    X, U, E = F(np.array(start, float), np.array(end, float), float(duration_s), v_end, A, B, X0, U0)
    wall = time.perf_counter() - t0
    stats = F.stats()
    X, U = np.array(X), np.array(U)
    ok = bool(stats.get("success", False))
    return TransitResult(np.linspace(0.0, duration_s, n + 1), X[0], X[1], X[2], U[0], U[1], float(E),
                         str(stats.get("return_status", "")), ok, wall)


# --------------------------------------------------------------------------- a rigid formation

@dataclass(frozen=True)
class FormationResult:
    t: np.ndarray            # (N + 1,) s from the start
    north: np.ndarray        # (K, N + 1) every vehicle's position at the nodes
    east: np.ndarray
    energy_j: float
    status: str
    success: bool
    solve_s: float


@lru_cache(maxsize=16)
def _formation_solver(n: int, k: int, n_planes: int, vmin: float, vmax: float,
                      hotel_w: float, drag_k: float) -> ca.Function:
    opti = ca.Opti()
    X = opti.variable(3, n + 1)
    U = opti.variable(2, n)
    x0, x1 = opti.parameter(3), opti.parameter(3)
    T, rho = opti.parameter(), opti.parameter()
    S = opti.parameter(k, 2)                         # (along, starboard) slot of each vehicle
    A = opti.parameter(max(n_planes, 1), 2 * (n + 1))
    b = opti.parameter(max(n_planes, 1), n + 1)
    P = opti.parameter(max(n_planes, 1), 2)          # the slot each half-plane applies to
    dt = T / n
    for j in range(n):
        opti.subject_to(X[:, j + 1] == _rk4(X[:, j], U[:, j], dt))
    opti.subject_to(X[:, 0] == x0)
    opti.subject_to(X[0:2, n] == x1[0:2])
    opti.subject_to(ca.cos(X[2, n]) == ca.cos(x1[2]))
    opti.subject_to(ca.sin(X[2, n]) == ca.sin(x1[2]))
    opti.subject_to(opti.bounded(-U[0, :] / rho, U[1, :], U[0, :] / rho))
    opti.subject_to(U[0, :] >= 0.1)
    energy = 0
    for i in range(k):
        # a point of a rigid body turning at r about the centre moving at v
        vi = ca.sqrt((U[0, :] - U[1, :] * S[i, 1]) ** 2 + (U[1, :] * S[i, 0]) ** 2)
        opti.subject_to(opti.bounded(vmin, vi, vmax))
        energy = energy + ca.sum2(hotel_w + drag_k * vi ** 3) * dt
    if n_planes:
        for j in range(n + 1):
            c, s_ = ca.cos(X[2, j]), ca.sin(X[2, j])
            pn = X[0, j] + P[:, 0] * c - P[:, 1] * s_
            pe = X[1, j] + P[:, 0] * s_ + P[:, 1] * c
            opti.subject_to(A[:, 2 * j] * pn + A[:, 2 * j + 1] * pe >= b[:, j])
    opti.minimize((energy + SMOOTH_W * k * ca.sum2(U[1, :] ** 2) * dt) / (k * hotel_w * T + 1.0))
    opti.solver("ipopt", {"expand": True, "print_time": False, "error_on_fail": False},
                {"print_level": 0, "sb": "yes", "max_iter": 500, "tol": 1e-8})
    return opti.to_function("formation", [x0, x1, T, rho, S, A, b, P, X, U], [X, U, energy])


def plan_formation_transit(start, end, duration_s: float, slots: np.ndarray, fleet: FleetSection,
                           guess_centre: np.ndarray, *, keep_out=(), area=None, dt_s: float = 4.0,
                           margin_m: float = 0.5) -> FormationResult:
    """Least-energy transit of a rigid formation (slots (K, 2): along, starboard offsets from the
    centre) from centre pose `start` to centre pose `end` in `duration_s`, every vehicle within
    its speed range and turn radius, every vehicle's path clear of the convex `keep_out` zones
    and inside a convex `area`. `guess_centre` (M, 2) is a clear centre path to start from.
    """
    vmin, _, vmax = fleet.speed_mps
    slots = np.asarray(slots, float).reshape(-1, 2)
    k = len(slots)
    n = max(20, int(math.ceil(duration_s / dt_s)))
    seg = np.hypot(*np.diff(guess_centre, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    si = np.linspace(0.0, s[-1], n + 1)
    gn, ge = np.interp(si, s, guess_centre[:, 0]), np.interp(si, s, guess_centre[:, 1])
    from fleetplan.timing.problem import _formation_radius
    rho = _formation_radius(slots, fleet) if k > 1 else fleet.turn_radius_m
    # round the guess's corners (a moving average about a turn radius long, ends held) so the
    # first iterate does not ask for turns no vehicle can make
    w = max(1, int(round(rho / max(s[-1] / n, 1e-6))))
    for _ in range(3):
        for arr in (gn, ge):
            pad = np.concatenate([np.full(w, arr[0]), arr, np.full(w, arr[-1])])
            sm = np.convolve(pad, np.ones(2 * w + 1) / (2 * w + 1), mode="valid")
            arr[1:-1] = sm[1:-1]
    gh = np.unwrap(np.arctan2(np.gradient(ge), np.gradient(gn)))
    gh += 2 * np.pi * np.round((start[2] - gh[0]) / (2 * np.pi))
    X0 = np.vstack([gn, ge, gh])
    dt = duration_s / n
    U0 = np.vstack([np.full(n, s[-1] / duration_s), np.diff(gh) / dt])
    c, sn_ = np.cos(gh), np.sin(gh)
    planes = []
    for a_, q_ in slots:
        pos = np.column_stack([gn + a_ * c - q_ * sn_, ge + a_ * sn_ + q_ * c])
        for z in keep_out:
            for a, bb in _with_neighbours(*_half_planes(z, pos, margin_m)):
                planes.append((a, bb, (a_, q_)))
        if area is not None:
            ring = np.array(area.exterior.coords)[:-1]
            centre = ring.mean(axis=0)
            for p, q in zip(ring, np.roll(ring, -1, axis=0)):
                nrm = np.array([-(q - p)[1], (q - p)[0]])
                nrm /= np.linalg.norm(nrm)
                if nrm @ (centre - p) < 0:
                    nrm = -nrm
                planes.append((np.tile(nrm, (n + 1, 1)), np.full(n + 1, nrm @ p + margin_m), (a_, q_)))
    m = len(planes)
    A = np.zeros((max(m, 1), 2 * (n + 1)))
    B = np.full((max(m, 1), n + 1), -1e9)
    PS = np.zeros((max(m, 1), 2))
    for j, (a, bb, sl) in enumerate(planes):
        A[j, 0::2], A[j, 1::2], B[j], PS[j] = a[:, 0], a[:, 1], bb, sl
    F = _formation_solver(n, k, m, float(vmin) * 1.003, float(vmax) * 0.999,
                          float(fleet.hotel_power_w), float(fleet.drag_k))
    t0 = time.perf_counter()
    X, U, E = F(np.array(start, float), np.array(end, float), float(duration_s), rho, slots, A, B, PS, X0, U0)
    wall = time.perf_counter() - t0
    stats = F.stats()
    X = np.array(X)
    c, sn_ = np.cos(X[2]), np.sin(X[2])
    north = np.array([X[0] + a_ * c - q_ * sn_ for a_, q_ in slots])
    east = np.array([X[1] + a_ * sn_ + q_ * c for a_, q_ in slots])
    return FormationResult(np.linspace(0.0, duration_s, n + 1), north, east, float(E),
                           str(stats.get("return_status", "")), bool(stats.get("success", False)), wall)
