"""Objective functions over the helm's decision space (heading, speed, depth), and their solver.

MOOS-IvP builds each behaviour's IvP function as pieces over its sub-domain and solves the
weighted sum by branch and bound.  Here an objective is a sum of *pieces*, each over one variable
(a vector on that variable's grid) or over heading x speed jointly (a matrix on a coarser
cell grid, constant within each cell, as MOOS's `uniform_piece = discrete @ course:3,speed:3`).
Separable pieces are summed per variable and maximised independently; a coupled piece is solved
exactly on the cell grid: within a cell the coupled term is constant, so the best heading and the
best speed in a cell are the separable maxima there.  Nothing enumerates heading x speed x depth.

Utilities follow MOOS's ZAIC conventions: 0..100 per function, times the behaviour's `pwt`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

try:   # np.interp's own compiled core: the same numbers without the wrapper's per-call checks
    from numpy._core.multiarray import interp as _interp
except ImportError:  # pragma: no cover - another numpy layout
    from numpy import interp as _np_interp

    def _interp(x, xp, fp, left=None, right=None):
        return _np_interp(x, xp, fp, left, right)


@dataclass(frozen=True, eq=False)
class Domain:
    """The decision grid: MOOS's `Domain = course:0:359:360, speed:0:4:21, depth:0:100:101`.

    `optional` names variables the helm may leave undecided without an all-stop (MOOS's
    `:optional`).  The coupled cell grid groups `hs_heading_cell` headings by `hs_speed_cell`
    speeds.
    """
    max_speed_mps: float = 3.0
    speed_step_mps: float = 0.05
    max_depth_m: float = 200.0
    depth_step_m: float = 0.25
    heading_step_deg: float = 1.0
    optional: frozenset = frozenset({"depth"})
    hs_heading_cell: int = 5
    hs_speed_cell: int = 4

    def __post_init__(self) -> None:
        n_h = int(round(360.0 / self.heading_step_deg))
        n_s = int(round(self.max_speed_mps / self.speed_step_mps)) + 1
        n_d = int(round(self.max_depth_m / self.depth_step_m)) + 1
        object.__setattr__(self, "heading_deg", np.arange(n_h) * self.heading_step_deg)
        object.__setattr__(self, "speed_mps", np.arange(n_s) * self.speed_step_mps)
        object.__setattr__(self, "depth_m", np.arange(n_d) * self.depth_step_m)
        kh, ks = self.hs_heading_cell, self.hs_speed_cell
        if n_h % kh:
            raise ValueError("hs_heading_cell must divide the number of headings")
        n_sc = -(-n_s // ks)
        object.__setattr__(self, "n_hc", n_h // kh)
        object.__setattr__(self, "n_sc", n_sc)
        # cell centres, at which coupled pieces are evaluated
        object.__setattr__(self, "cell_heading_deg",
                           (np.arange(n_h // kh) * kh + (kh - 1) / 2.0) * self.heading_step_deg)
        s_idx = np.minimum(np.arange(n_sc) * ks + (ks - 1) / 2.0, n_s - 1)
        object.__setattr__(self, "cell_speed_mps", s_idx * self.speed_step_mps)
        h = np.radians(self.cell_heading_deg)
        # unit velocity components of each coupled cell (x east = sin, y north = cos)
        object.__setattr__(self, "cell_vx", np.sin(h)[:, None] * self.cell_speed_mps[None, :])
        object.__setattr__(self, "cell_vy", np.cos(h)[:, None] * self.cell_speed_mps[None, :])
        object.__setattr__(self, "cell_vx32", self.cell_vx.ravel().astype(np.float32))
        object.__setattr__(self, "cell_vy32", self.cell_vy.ravel().astype(np.float32))
        # the solver's fixed helpers: row indices of the cell grids, the speed grid's padding
        object.__setattr__(self, "hc_index", np.arange(n_h // kh))
        object.__setattr__(self, "sc_index", np.arange(n_sc))
        object.__setattr__(self, "s_pad", np.full(n_sc * ks - n_s, -np.inf))

    def snap_heading(self, heading_deg: float) -> float:
        return float(self.heading_deg[int(round((heading_deg % 360.0) / self.heading_step_deg)) % len(self.heading_deg)])


# -- ZAIC-style one-variable pieces ---------------------------------------------------------

_PIECES: dict = {}          # (id(grid), parameters) -> (grid, piece): see `zaic_peak`
_PIECES_MAX = 4096


def zaic_peak(grid: np.ndarray, summit: float, peakwidth: float, basewidth: float,
              summitdelta: float = 0.0, minutil: float = 0.0, maxutil: float = 100.0,
              wrap: float | None = None) -> np.ndarray:
    """MOOS ZAIC_PEAK: flat-topped (or `summitdelta`-sloped) peak, linear skirts of `basewidth`.

    Utility falls linearly from maxutil at the summit to maxutil - summitdelta at `peakwidth`
    from it, then to minutil at `peakwidth + basewidth`.  `wrap` is the period of a circular
    variable (360 for heading).

    A piece is a pure function of its arguments, and most behaviours ask for the same one at
    every helm iteration (a constant depth, a leg's speed): it is built once and handed out
    read-only (the cache holds the grid, so its id cannot be reused while the entry lives)."""
    if wrap:       # headings: the summit follows the vehicle, a cache would only miss
        return _zaic_peak(grid, summit, peakwidth, basewidth, summitdelta, minutil, maxutil, wrap)
    key = (id(grid), summit, peakwidth, basewidth, summitdelta, minutil, maxutil, wrap)
    hit = _PIECES.get(key)
    if hit is not None and hit[0] is grid:
        return hit[1]
    out = _zaic_peak(grid, summit, peakwidth, basewidth, summitdelta, minutil, maxutil, wrap)
    if len(_PIECES) >= _PIECES_MAX:
        _PIECES.clear()
    out.flags.writeable = False
    _PIECES[key] = (grid, out)
    return out


_SORTED: dict = {}          # id(grid) -> (grid, sorted float64?, first, last): see `_wrapped_distance`


def _wrapped_distance(grid: np.ndarray, summit: float, wrap: float) -> np.ndarray:
    """|(grid - summit + wrap/2) mod wrap - wrap/2|, the same bits as with np.remainder.

    numpy's float remainder is slow (fmod and a sign fix per element, half a heading
    ZAIC's cost). On a sorted grid x = grid - summit + wrap/2 is sorted, and while
    -wrap <= x < 2 wrap the remainder is x + wrap below 0 (the very sum numpy's sign fix
    makes), x on [0, wrap) and x - wrap above (exact, by Sterbenz's lemma, as fmod is):
    two index searches and two slice updates."""
    half = wrap / 2.0
    x = grid - summit
    x += half
    hit = _SORTED.get(id(grid))
    if hit is None or hit[0] is not grid:
        if len(_SORTED) >= 256:
            _SORTED.clear()
        ok = bool(grid.ndim == 1 and grid.size > 0 and grid.dtype == np.float64
                  and np.all(grid[1:] >= grid[:-1]))
        # the grid's ends as Python floats: x's ends are then (g - summit) + half, the very
        # IEEE sums numpy makes, without reading numpy scalars back
        hit = _SORTED[id(grid)] = (grid, ok, float(grid[0]) if ok else 0.0,
                                   float(grid[-1]) if ok else 0.0)
    if hit[1] and -wrap <= (hit[2] - summit) + half and (hit[3] - summit) + half < 2.0 * wrap:
        i0 = int(x.searchsorted(0.0))
        i1 = int(x.searchsorted(wrap))
        if i0:
            x[:i0] += wrap
        if i1 < len(x):
            x[i1:] -= wrap
    else:
        x %= wrap
    x -= half
    return np.abs(x, out=x)


def _zaic_peak(grid, summit, peakwidth, basewidth, summitdelta, minutil, maxutil, wrap) -> np.ndarray:
    if wrap:
        d = _wrapped_distance(grid, summit, wrap)
    else:
        d = np.abs(grid - summit)
    sd = summitdelta if peakwidth > 0 else 0.0
    edge = min(maxutil, maxutil - sd)
    if peakwidth > 0 and basewidth > 0:
        xp, fp = (0.0, peakwidth, peakwidth + basewidth), (maxutil, edge, minutil)
    elif peakwidth > 0:
        xp, fp = (0.0, peakwidth, peakwidth * (1 + 1e-12)), (maxutil, edge, minutil)
    elif basewidth > 0:
        xp, fp = (0.0, basewidth), (maxutil, minutil)
    else:
        return np.where(d <= 0, maxutil, minutil).astype(float)
    return _interp(d, xp, fp, None, minutil)   # np.interp(d, xp, fp, right=minutil)


def zaic_leq(grid: np.ndarray, summit: float, basewidth: float,
             minutil: float = 0.0, maxutil: float = 100.0) -> np.ndarray:
    """MOOS ZAIC_LEQ: full utility up to `summit`, falling linearly to minutil over basewidth."""
    out = np.full(grid.shape, maxutil, dtype=float)
    over = grid > summit
    if basewidth > 0:
        out[over] = np.maximum(minutil, maxutil - (maxutil - minutil) * (grid[over] - summit) / basewidth)
    else:
        out[over] = minutil
    return out


def zaic_heq(grid: np.ndarray, summit: float, basewidth: float,
             minutil: float = 0.0, maxutil: float = 100.0) -> np.ndarray:
    """MOOS ZAIC_HEQ: full utility from `summit` up, falling linearly below it over basewidth."""
    out = np.full(grid.shape, maxutil, dtype=float)
    under = grid < summit
    if basewidth > 0:
        out[under] = np.maximum(minutil, maxutil - (maxutil - minutil) * (summit - grid[under]) / basewidth)
    else:
        out[under] = minutil
    return out


@dataclass
class Objective:
    """A behaviour's objective: pieces on heading, speed, depth (1-D) and heading x speed cells."""
    pwt: float = 100.0
    heading: np.ndarray | None = None
    speed: np.ndarray | None = None
    depth: np.ndarray | None = None
    hs: np.ndarray | None = None     # (domain.n_hc, domain.n_sc) on the coupled cell grid

    @property
    def variables(self) -> tuple[str, ...]:
        v = []
        if self.heading is not None or self.hs is not None:
            v.append("heading")
        if self.speed is not None or self.hs is not None:
            v.append("speed")
        if self.depth is not None:
            v.append("depth")
        return tuple(v)

    def finite(self) -> bool:
        return all(a is None or bool(np.isfinite(a).all()) for a in (self.heading, self.speed, self.depth, self.hs))


def coupled_heading_speed(domain: Domain, heading_util: np.ndarray, speed_util: np.ndarray,
                          heading_pct: float = 50.0, speed_pct: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """MOOS's OF_Coupler for separable course and speed functions: a weighted sum, kept separable."""
    tot = heading_pct + speed_pct
    return heading_util * (heading_pct / tot), speed_util * (speed_pct / tot)


@dataclass(frozen=True)
class Solution:
    heading_deg: float | None
    speed_mps: float | None
    depth_m: float | None
    utility: float


def solve(domain: Domain, objectives: list[Objective]) -> Solution:
    """The decision maximising sum(pwt * utility) over the objectives' variables."""
    hs_t, h_t, s_t, d_t = [], [], [], []
    for o in objectives:
        w = o.pwt
        if o.heading is not None:
            h_t.append((o.heading, w))
        if o.speed is not None:
            s_t.append((o.speed, w))
        if o.depth is not None:
            d_t.append((o.depth, w))
        if o.hs is not None:
            hs_t.append((o.hs, w))
    util = 0.0
    heading = speed = depth = None
    if d_t:
        i, best = _facts(domain, d_t).best()
        depth, util = float(domain.depth_m[i]), util + best
    if not hs_t:
        if h_t:
            i, best = _facts(domain, h_t).best()
            heading, util = float(domain.heading_deg[i]), util + best
        if s_t:
            i, best = _facts(domain, s_t).best()
            speed, util = float(domain.speed_mps[i]), util + best
        return Solution(heading, speed, depth, util)
    kh, ks = domain.hs_heading_cell, domain.hs_speed_cell
    HS = _weighted_sum(hs_t)
    H = _weighted_sum(h_t) if h_t else np.zeros(len(domain.heading_deg))
    Hc = H.reshape(domain.n_hc, kh)
    h_in = Hc.argmax(axis=1)
    h_best = Hc[domain.hc_index, h_in]
    if s_t:
        s_in, s_best = _facts(domain, s_t).cells()
    else:
        s_in, s_best = _Facts(domain, np.zeros(len(domain.speed_mps))).cells()
    total = HS + h_best[:, None] + s_best[None, :]
    flat = int(total.argmax())
    ci, cj = divmod(flat, domain.n_sc)
    hi = ci * kh + int(h_in[ci])
    si = cj * ks + int(s_in[cj])
    return Solution(float(domain.heading_deg[hi]), float(domain.speed_mps[si]), depth,
                    util + float(total[ci, cj]))


def _weighted_sum(terms) -> np.ndarray:
    """sum(piece * pwt), added up in the objectives' order."""
    piece, w = terms[0]
    acc = piece * w
    for piece, w in terms[1:]:
        acc = acc + piece * w
    return acc


class _Facts:
    """One decision variable's weighted sum and what the solver reads of it: the best index
    and value, and per coupled cell (speeds) the best index and value."""
    __slots__ = ("domain", "arr", "_best", "_cells")

    def __init__(self, domain: Domain, arr: np.ndarray) -> None:
        self.domain, self.arr, self._best, self._cells = domain, arr, None, None

    def best(self) -> tuple[int, float]:
        if self._best is None:
            i = int(self.arr.argmax())
            self._best = (i, float(self.arr[i]))
        return self._best

    def cells(self) -> tuple[np.ndarray, np.ndarray]:
        if self._cells is None:
            dom, S = self.domain, self.arr
            Sp = np.concatenate([S, dom.s_pad]) if len(dom.s_pad) else S
            Sc = Sp.reshape(dom.n_sc, dom.hs_speed_cell)
            s_in = Sc.argmax(axis=1)
            self._cells = (s_in, Sc[dom.sc_index, s_in])
        return self._cells


_FACTS: dict = {}     # (id(piece), pwt, id(domain)) -> (piece, domain, facts)


def _facts(domain: Domain, terms) -> _Facts:
    """The facts of a variable's terms. A lone read-only piece (a cached ZAIC: a constant
    depth, a leg's speed) is the same at every iteration, and so are its facts: kept."""
    if len(terms) == 1 and not terms[0][0].flags.writeable:
        piece, w = terms[0]
        key = (id(piece), w, id(domain))
        hit = _FACTS.get(key)
        if hit is not None and hit[0] is piece and hit[1] is domain:
            return hit[2]
        facts = _Facts(domain, piece * w)
        if len(_FACTS) >= 4096:
            _FACTS.clear()
        _FACTS[key] = (piece, domain, facts)
        return facts
    return _Facts(domain, _weighted_sum(terms))
