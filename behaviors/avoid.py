"""BHV_AvoidCollision: keep clear of other vehicles, a coupled heading x speed objective.

Contacts come from the blackboard's ledger (`NODE_REPORT` posts, or `Blackboard.set_contact`),
dead-reckoned to the helm time.  For each candidate (heading, speed) cell the closest point of
approach over `time_on_leg` seconds is computed (numpy, all cells at once); utility is 0 at or
inside `min_util_cpa_dist`, 100 at or beyond `max_util_cpa_dist`, linear between (MOOS's
AOF_AvoidCollision).  A contact counts with full weight inside `pwt_inner_dist`, none beyond
`pwt_outer_dist` (`pwt_grade = linear|quadratic|quasi` between), and is ignored beyond
`completed_dist`.  MOOS spawns one behaviour per contact (`templating = spawn`,
`contact = to-be-set`); here one behaviour with no named `contact` handles every contact in the
ledger, each contact's term weighted as its own behaviour would be.
"""

from __future__ import annotations

import math

import numpy as np

from behaviors.behavior import Behavior
from behaviors.behavior import param_number as _num
from behaviors.objective import Objective


class AvoidCollision(Behavior):
    kind = "BHV_AvoidCollision"
    decides = ("heading", "speed")

    def __init__(self, name=None, **params):
        self.contact = ""
        self.pwt_outer_dist = 200.0
        self.pwt_inner_dist = 50.0
        self.min_util_cpa_dist = 10.0
        self.max_util_cpa_dist = 75.0
        self.completed_dist = 500.0
        self.pwt_grade = "quasi"
        self.collision_depth = 0.0
        self.time_on_leg = 120.0
        super().__init__(name, **params)

    def set_param(self, param, value):
        v = value.strip()
        if param == "contact":
            self.contact = "" if v.lower() in ("to-be-set", "all", "") else v
        elif param == "pwt_outer_dist":
            self.pwt_outer_dist = _num(v)
        elif param == "pwt_inner_dist":
            self.pwt_inner_dist = _num(v)
        elif param == "min_util_cpa_dist":
            self.min_util_cpa_dist = _num(v)
        elif param == "max_util_cpa_dist":
            self.max_util_cpa_dist = _num(v)
        elif param == "completed_dist":
            self.completed_dist = _num(v)
        elif param == "pwt_grade":
            if v.lower() not in ("linear", "quadratic", "quasi"):
                return False
            self.pwt_grade = v.lower()
        elif param == "collision_depth":
            self.collision_depth = _num(v)
        elif param == "time_on_leg":
            self.time_on_leg = max(1.0, _num(v))
        elif param in ("roc_max_heighten", "roc_max_dampen"):
            pass
        else:
            return super().set_param(param, value)
        return True

    def _weight(self, r: float) -> float:
        if r <= self.pwt_inner_dist:
            return 1.0
        if r >= self.pwt_outer_dist:
            return 0.0
        pct = (self.pwt_outer_dist - r) / max(1e-9, self.pwt_outer_dist - self.pwt_inner_dist)
        if self.pwt_grade == "quadratic":
            return pct * pct
        if self.pwt_grade == "quasi":
            return pct ** 1.5
        return pct

    def on_run_state(self):
        if not self.update_platform():
            return None
        if self.collision_depth > 0 and self.osd > self.collision_depth:
            return None
        contacts = self.bb.contacts
        if self.contact:
            c = contacts.get(self.contact)
            chosen = [c] if c is not None else []
        else:
            chosen = list(contacts.values())
        dom = self.domain
        if not chosen:
            return None
        # one row per contact: relative position and contact velocity
        rows = []
        for c in chosen:
            cx, cy = c.at(self.time_s)
            px, py = cx - self.osx, cy - self.osy
            r = math.hypot(px, py)
            if r > self.completed_dist:
                continue
            w = self._weight(r)
            if w <= 0:
                continue
            h = math.radians(c.heading_deg)
            rows.append((px, py, c.speed_mps * math.sin(h), c.speed_mps * math.cos(h), w))
        if not rows:
            return None
        a = np.asarray(rows, dtype=np.float32)   # float32: 0.1 mm at 1 km, half the memory traffic
        px, py, cvx, cvy = (a[:, i:i + 1] for i in range(4))
        w = a[:, 4]
        # velocity of each contact relative to ownship, per candidate (heading, speed) cell
        wx = np.subtract(cvx, dom.cell_vx32)
        wy = np.subtract(cvy, dom.cell_vy32)
        w2 = wx * wx
        w2 += wy * wy
        dot = px * wx
        dot += py * wy
        np.maximum(w2, 1e-12, out=w2)
        t = np.divide(dot, w2, out=wx)            # time of closest approach, clipped to [0, T]
        np.negative(t, out=t)
        np.maximum(t, 0.0, out=t)
        np.minimum(t, self.time_on_leg, out=t)
        # squared CPA range |p + w t|^2 = p^2 + t (2 p.w + t |w|^2), computed in place
        c = w2
        c *= t
        c += dot
        c += dot
        c *= t
        c += px * px + py * py
        np.maximum(c, 0.0, out=c)
        np.sqrt(c, out=c)
        span = max(1e-9, self.max_util_cpa_dist - self.min_util_cpa_dist)
        c -= self.min_util_cpa_dist
        c *= 100.0 / span
        np.maximum(c, 0.0, out=c)
        np.minimum(c, 100.0, out=c)
        hs = (w @ c).astype(np.float64).reshape(dom.n_hc, dom.n_sc)
        self.post("AVOIDING", "true")
        return Objective(pwt=self.pwt, hs=hs)

    def on_inactive_state(self):
        self.post("AVOIDING", "false")


BEHAVIORS = (AvoidCollision,)
