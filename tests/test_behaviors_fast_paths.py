"""The helm's shortcuts give the very numbers of the plain computations they stand for, bit for bit.

Each shortcut (kept results, a remainder without numpy's remainder, reused grids) is checked
against the straightforward formula it replaces, on inputs that include the edge cases.
"""

import math

import numpy as np
import pytest

from behaviors.avoid import AvoidCollision
from behaviors.behavior import Behavior
from behaviors.blackboard import Blackboard
from behaviors.objective import Domain, Objective, _wrapped_distance, solve, zaic_peak

DOM = Domain(max_speed_mps=3.0, max_depth_m=20.0, optional=frozenset())


def plain_wrapped(grid, summit, wrap):
    half = wrap / 2.0
    return np.abs((grid - summit + half) % wrap - half)


def summits():
    rng = np.random.default_rng(7)
    out = list(rng.uniform(0.0, 360.0, 3000)) + [0.0, 180.0, 359.99999999999994, 1e-300, 5e-324]
    for k in range(360):
        out += [float(k), k + 0.5, float(np.nextafter(k, 361.0)), float(np.nextafter(float(k), -1.0))]
    return out


def test_wrapped_distance_equals_numpys_remainder_bit_for_bit():
    grid = DOM.heading_deg
    for s in summits():
        assert _wrapped_distance(grid, s, 360.0).tobytes() == plain_wrapped(grid, s, 360.0).tobytes(), s


@pytest.mark.parametrize("summit", [-725.5, 1e6, 720.0, -360.0, math.inf, math.nan])
def test_wrapped_distance_outside_one_turn_falls_back_to_the_remainder(summit):
    grid = DOM.heading_deg
    with np.errstate(invalid="ignore"):
        want = plain_wrapped(grid, summit, 360.0)
        got = _wrapped_distance(grid, summit, 360.0)
    assert np.array_equal(got, want, equal_nan=True)


def test_wrapped_distance_on_an_unsorted_grid_is_still_exact():
    grid = np.random.default_rng(3).permutation(DOM.heading_deg)
    for s in (0.0, 17.3, 181.25, 359.9):
        assert _wrapped_distance(grid, s, 360.0).tobytes() == plain_wrapped(grid, s, 360.0).tobytes()


def plain_solve(domain, objectives):
    """The solver without kept facts (the algorithm of `solve`, written out)."""
    H = S = D = HS = None
    for o in objectives:
        w = o.pwt
        if o.heading is not None:
            H = o.heading * w if H is None else H + o.heading * w
        if o.speed is not None:
            S = o.speed * w if S is None else S + o.speed * w
        if o.depth is not None:
            D = o.depth * w if D is None else D + o.depth * w
        if o.hs is not None:
            HS = o.hs * w if HS is None else HS + o.hs * w
    util, heading, speed, depth = 0.0, None, None, None
    if D is not None:
        i = int(np.argmax(D))
        depth, util = float(domain.depth_m[i]), util + float(D[i])
    if HS is None:
        if H is not None:
            i = int(np.argmax(H))
            heading, util = float(domain.heading_deg[i]), util + float(H[i])
        if S is not None:
            i = int(np.argmax(S))
            speed, util = float(domain.speed_mps[i]), util + float(S[i])
        return heading, speed, depth, util
    kh, ks = domain.hs_heading_cell, domain.hs_speed_cell
    H = np.zeros(len(domain.heading_deg)) if H is None else H
    S = np.zeros(len(domain.speed_mps)) if S is None else S
    Hc = H.reshape(domain.n_hc, kh)
    h_in = Hc.argmax(axis=1)
    h_best = Hc[np.arange(domain.n_hc), h_in]
    pad = domain.n_sc * ks - len(S)
    Sc = (np.concatenate([S, np.full(pad, -np.inf)]) if pad else S).reshape(domain.n_sc, ks)
    s_in = Sc.argmax(axis=1)
    s_best = Sc[np.arange(domain.n_sc), s_in]
    total = HS + h_best[:, None] + s_best[None, :]
    ci, cj = divmod(int(np.argmax(total)), domain.n_sc)
    return (float(domain.heading_deg[ci * kh + int(h_in[ci])]), float(domain.speed_mps[cj * ks + int(s_in[cj])]),
            depth, util + float(total[ci, cj]))


@pytest.mark.parametrize("seed", range(6))
def test_solver_with_kept_facts_decides_as_the_plain_solver(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        speed = round(float(rng.uniform(0.5, 2.0)), 1)          # repeats: the cached pieces come back
        depth = float(rng.integers(0, 20))
        objs = [Objective(pwt=100.0, heading=zaic_peak(DOM.heading_deg, rng.uniform(0, 360), 0, 180, 50, wrap=360),
                          speed=zaic_peak(DOM.speed_mps, speed, speed / 2, 1.6, 20.0)),
                Objective(pwt=100.0, depth=zaic_peak(DOM.depth_m, depth, 3.0, 100.0, 50.0))]
        if rng.uniform() < 0.5:
            objs.append(Objective(pwt=300.0, hs=rng.uniform(0, 100, (DOM.n_hc, DOM.n_sc))))
        if rng.uniform() < 0.3:
            objs.append(Objective(pwt=50.0, speed=zaic_peak(DOM.speed_mps, 1.0, 0.0, 0.5)))
        sol = solve(DOM, objs)
        assert (sol.heading_deg, sol.speed_mps, sol.depth_m, sol.utility) == plain_solve(DOM, objs)


def plain_avoid_hs(beh, bb, t):
    """AvoidCollision's coupled grid computed in full (its formula with nothing kept)."""
    dom = beh.domain
    rows = []
    for c in bb.contacts.values():
        cx, cy = c.at(t)
        px, py = cx - beh.osx, cy - beh.osy
        r = math.hypot(px, py)
        w = beh._weight(r)
        if r > beh.completed_dist or w <= 0:
            continue
        h = math.radians(c.heading_deg)
        rows.append((px, py, c.speed_mps * math.sin(h), c.speed_mps * math.cos(h), w))
    a = np.asarray(rows, dtype=np.float32)
    px, py, cvx, cvy = (a[:, i:i + 1] for i in range(4))
    w = a[:, 4]
    wx = np.subtract(cvx, dom.cell_vx32)
    wy = np.subtract(cvy, dom.cell_vy32)
    w2 = wx * wx
    w2 += wy * wy
    dot = px * wx
    dot += py * wy
    np.maximum(w2, 1e-12, out=w2)
    t_cpa = np.divide(dot, w2, out=wx)
    np.negative(t_cpa, out=t_cpa)
    np.maximum(t_cpa, 0.0, out=t_cpa)
    np.minimum(t_cpa, beh.time_on_leg, out=t_cpa)
    c = w2
    c *= t_cpa
    c += dot
    c += dot
    c *= t_cpa
    c += px * px + py * py
    np.maximum(c, 0.0, out=c)
    np.sqrt(c, out=c)
    span = max(1e-9, beh.max_util_cpa_dist - beh.min_util_cpa_dist)
    c -= beh.min_util_cpa_dist
    c *= 100.0 / span
    np.maximum(c, 0.0, out=c)
    np.minimum(c, 100.0, out=c)
    return (w @ c).astype(np.float64).reshape(dom.n_hc, dom.n_sc)


def test_avoid_grid_with_kept_relative_velocities_is_the_full_computation():
    bb = Blackboard("abe")
    beh = AvoidCollision(name="avoid", min_util_cpa_dist=1, max_util_cpa_dist=2, pwt_inner_dist=4,
                         pwt_outer_dist=8, completed_dist=16, pwt_grade="linear", time_on_leg=15)
    beh.attach(bb, DOM, 0.0)
    bb.set_contact("ben", 3.0, 1.0, 250.0, 1.4, 0.0, 0.0)
    bb.set_contact("cal", -2.0, 4.0, 91.0, 0.9, 0.0, 0.5)
    for k in range(12):                   # ownship moves; the contacts report again now and then
        t = 0.5 * k
        bb.time_s = t
        bb.set_nav(0.3 * k, 0.1 * k, 10.0 * k, 1.2)
        if k == 5:
            bb.set_contact("cal", -1.0, 4.5, 93.0, 1.0, 0.0, t)
        if k == 8:
            bb.set_contact("dee", 1.0, 2.5, 10.0, 0.0, 0.0, t)
        beh.time_s = t
        beh._posts = []
        obj = beh.on_run_state()
        assert obj.hs.tobytes() == plain_avoid_hs(beh, bb, t).tobytes(), k


def test_conditions_are_evaluated_again_only_when_the_blackboard_changed():
    bb = Blackboard()
    b = Behavior(name="b", condition=["MODE == SURVEY", "LEG > 2"])
    b.attach(bb, DOM, 0.0)
    assert not b.check_conditions()              # nothing posted yet: false
    bb.post("MODE", "ACTIVE:SURVEY")
    bb.post("LEG", 3.0)
    assert b.check_conditions()
    assert b.check_conditions()                  # nothing posted since: the kept result
    bb.post("LEG", 2.0)
    assert not b.check_conditions()
    bb.post("OTHER", 1.0)                        # a variable it does not read
    assert not b.check_conditions()
    bb.post("LEG", 4.0)
    assert b.check_conditions()
