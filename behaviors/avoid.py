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
        vels = []                                   # the rows' contact velocities (a cache key)
        now, osx, osy = self.time_s, self.osx, self.osy
        trig = self.__dict__.setdefault("_trig", {})
        completed, inner, outer = self.completed_dist, self.pwt_inner_dist, self.pwt_outer_dist
        for c in chosen:
            # a contact's heading only changes with its next report: its sine and cosine too
            hit = trig.get(c.name)
            if hit is None or hit[0] is not c:
                h = math.radians(c.heading_deg)
                sin_h, cos_h = math.sin(h), math.cos(h)
                hit = trig[c.name] = (c, sin_h, cos_h, (c.speed_mps * sin_h, c.speed_mps * cos_h))
            _, sin_h, cos_h, vel = hit
            dt = max(0.0, now - c.time_s)          # Contact.at, term for term
            px = c.x_m + c.speed_mps * dt * sin_h - osx
            py = c.y_m + c.speed_mps * dt * cos_h - osy
            r = math.hypot(px, py)
            if r > completed:
                continue
            if r <= inner:                          # `_weight`, its first two cases inline
                w = 1.0
            elif r >= outer:
                continue
            else:
                w = self._weight(r)
                if w <= 0:
                    continue
            rows.append((px, py, vel[0], vel[1], w))
            vels.append(vel)
        if not rows:
            return None
        a = np.asarray(rows, dtype=np.float32)   # float32: 0.1 mm at 1 km, half the memory traffic
        px, py, w = a[:, 0:1], a[:, 1:2], a[:, 4]
        wx, wy, w2, nw2 = self._relative_velocity(tuple(vels), a)
        dot = px * wx
        dot += py * wy
        t = np.divide(dot, nw2)                    # time of closest approach, clipped to [0, T]
        np.maximum(t, 0.0, out=t)
        np.minimum(t, self.time_on_leg, out=t)
        # squared CPA range |p + w t|^2 = p^2 + t (2 p.w + t |w|^2), computed in place
        c = w2 * t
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
        if len(rows) == 1 and rows[0][4] == 1.0:
            hs = c.astype(np.float64).reshape(dom.n_hc, dom.n_sc)    # w @ c of one full weight
        else:
            hs = (w @ c).astype(np.float64).reshape(dom.n_hc, dom.n_sc)
        self.post("AVOIDING", "true")
        return Objective(pwt=self.pwt, hs=hs)

    def _relative_velocity(self, key, a):
        """Each contact's velocity relative to ownship in every (heading, speed) cell, with
        |w|^2 (floored) and its negative. They depend on the contacts' reported velocities
        only, not on where anyone is, so they are kept until a contact reports again (the
        float32 grids, bit for bit, as computed in full)."""
        dom = self.domain
        hit = self.__dict__.get("_relvel")
        if hit is not None and hit[0] == key and hit[1] is dom:
            return hit[2]
        cvx, cvy = a[:, 2:3], a[:, 3:4]
        wx = np.subtract(cvx, dom.cell_vx32)
        wy = np.subtract(cvy, dom.cell_vy32)
        w2 = wx * wx
        w2 += wy * wy
        np.maximum(w2, 1e-12, out=w2)
        # -(p.w / |w|^2) is p.w / -|w|^2 exactly (IEEE division is sign-symmetric)
        grids = (wx, wy, w2, np.negative(w2))
        for g in grids:
            g.flags.writeable = False
        self._relvel = (key, dom, grids)
        return grids

    def on_inactive_state(self):
        self.post("AVOIDING", "false")


BEHAVIORS = (AvoidCollision,)
