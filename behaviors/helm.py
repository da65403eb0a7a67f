"""The helm (pHelmIvP's HelmIvP + HelmEngine): modes, behaviours, arbitration, all-stop.

Each `step(time_s)`:
  1. (at construction) posts the file's `initialize` values (`initialize_` only if unset);
  2. evaluates the mode declarations and posts the mode variables;
  3. iterates every behaviour in file order (flags, states, objectives);
  4. applies the behaviours' posts to the blackboard (after all have run, as pHelmIvP does);
  5. solves the weighted objectives and posts DESIRED_HEADING / DESIRED_SPEED / DESIRED_DEPTH,
     or IVPHELM_ALLSTOP with the reason: `BehaviorError` (a behaviour posted BHV_ERROR, e.g. an
     OpRegion breach), `NothingToDo` (no objective), `MissingDecVars:heading,...`.  As MOOS, the
     first iteration without a decision keeps the previous desires (a grace step for mode
     changes), then desires drop to zero.
Time is the helm time handed in (seconds since the plan epoch), never the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from behaviors.behavior import Behavior
from behaviors.blackboard import Blackboard, auto_value
from behaviors.modes import ModeSet
from behaviors.objective import Domain, Objective, solve

_UNSET = object()
DECISION_VARS = {"heading": "DESIRED_HEADING", "speed": "DESIRED_SPEED", "depth": "DESIRED_DEPTH"}


@dataclass(frozen=True)
class Decision:
    """One helm iteration's outcome."""
    time_s: float
    iteration: int
    heading_deg: float | None
    speed_mps: float | None
    depth_m: float | None
    allstop: str                                  # "clear" or the reason
    posts: tuple = ()                             # (var, value) sent out this iteration
    states: dict = field(default_factory=dict)    # behaviour name -> state
    modes: dict = field(default_factory=dict)
    errors: tuple = ()                            # BHV_ERROR texts posted this iteration

    @property
    def ok(self) -> bool:
        return self.allstop == "clear"


_DECISION_FIELDS = tuple(f.name for f in fields(Decision))


def _decision(*values) -> Decision:
    """Decision(*values), built without the frozen dataclass's __init__: that sets each of the
    ten fields through object.__setattr__, a cost paid at every helm iteration."""
    d = object.__new__(Decision)
    d.__dict__.update(zip(_DECISION_FIELDS, values))
    return d


class Helm:
    def __init__(self, behaviors=(), modes: ModeSet | None = None, domain: Domain | None = None,
                 blackboard: Blackboard | None = None, initialize=(), ownship: str = "") -> None:
        self.domain = domain or Domain()
        self.bb = blackboard or Blackboard(ownship)
        if ownship:
            self.bb.ownship = ownship
        self.modes = modes or ModeSet()
        self.behaviors: list[Behavior] = []
        self.initialize: list[tuple[str, object, bool]] = []   # (var, value, deferred)
        for item in initialize:
            var, value = item[0], item[1]
            deferred = bool(item[2]) if len(item) > 2 else False
            self.initialize.append((var, auto_value(value) if isinstance(value, str) else value, deferred))
        self.iteration = 0
        self.allstop = ""
        self._no_decisions = 0
        self._last_out: dict[str, object] = {}
        self._last = {"heading": None, "speed": None, "depth": None}
        self._started = False
        for b in behaviors:
            self.add(b)
        # `initialize` values post when the helm starts (here), so anything posted afterwards,
        # e.g. the agent's DEPLOY = true, overrides them as in pHelmIvP
        for var, value, deferred in self.initialize:
            if deferred and self.bb.has(var):
                continue
            self.bb.post(var, value)

    def add(self, behavior: Behavior) -> Behavior:
        names = {b.name for b in self.behaviors}
        if behavior.name in names:
            raise ValueError(f"two behaviours named '{behavior.name}'")
        self.behaviors.append(behavior)
        if self._started:
            behavior.attach(self.bb, self.domain, self.bb.time_s)
        return behavior

    def remove(self, name: str) -> Behavior:
        b = self.behavior(name)
        self.behaviors.remove(b)
        return b

    def behavior(self, name: str) -> Behavior:
        for b in self.behaviors:
            if b.name == name:
                return b
        raise KeyError(name)

    def post(self, var: str, value) -> None:
        """An outside post (from the agent, the bus, a test) into the blackboard."""
        self.bb.post(var, value)

    def _start(self, time_s: float) -> None:
        self._started = True
        for b in self.behaviors:
            b.attach(self.bb, self.domain, time_s)

    def step(self, time_s: float) -> Decision:
        bb = self.bb
        bb.time_s = time_s
        if not self._started:
            self._start(time_s)
        self.iteration += 1
        out: list[tuple[str, object]] = []
        mode_vals = {}
        if self.modes:
            mode_vals = self.modes.evaluate(bb.get)
            for var, val in mode_vals.items():
                bb.post(var, val)
                self._emit(out, var, val, False)
        objectives: list[Objective] = []
        owners: list[Behavior] = []
        halted = False
        states = {}
        posters: list[Behavior] = []      # those with posts, applied once all have run
        iteration = self.iteration
        behaviors = self.behaviors
        finished = False
        for b in behaviors:
            try:
                obj = b.iterate(time_s, iteration)
            except Exception as exc:          # a faulty behaviour halts the helm; it never crashes it
                obj = None
                b.post_error(f"internal error: {type(exc).__name__}: {exc}")
            if obj is not None:
                objectives.append(obj)
                owners.append(b)
            if not b.state_ok:
                halted = True
            if b._posts:
                posters.append(b)
            states[b.name] = state = b.state
            if state == "completed":
                finished = True
        if finished:                  # completed behaviours leave the set, as in MOOS
            self.behaviors = [b for b in behaviors if b.state != "completed"]
        last_out = self._last_out
        bhv_errors: list[str] = []
        for b in posters:
            who = b.name
            for var, val, rep in b._posts:
                bb.post(var, val)
                if var == "BHV_ERROR":
                    bhv_errors.append(str(val))
                if not rep:           # `_emit`, inline: most iterations post a few of these
                    k = (who, var)
                    if last_out.get(k, _UNSET) == val:
                        continue
                    last_out[k] = val
                out.append((var, val))
        sol = solve(self.domain, objectives) if objectives else None
        nan_errors: list[str] = []
        if sol is not None and not math.isfinite(sol.utility):
            # MOOS drops a function holding NaN and reports it; find the culprits only when needed
            good = []
            for b, o in zip(owners, objectives):
                if o.finite():
                    good.append(o)
                else:
                    msg = f"{b.name}: NaN detected in objective function"
                    bb.post("BHV_ERROR", msg)
                    out.append(("BHV_ERROR", msg))
                    nan_errors.append(msg)
                    halted = True
            objectives = good
            sol = solve(self.domain, objectives) if objectives else None
        reason = "clear"
        if halted:
            reason = "BehaviorError"
        elif not objectives:
            reason = "NothingToDo"
        else:
            missing = None
            if sol.heading_deg is None or sol.speed_mps is None or sol.depth_m is None:
                missing = [v for v, got in (("heading", sol.heading_deg), ("speed", sol.speed_mps),
                                            ("depth", sol.depth_m))
                           if got is None and v not in self.domain.optional]
            if missing:
                reason = "MissingDecVars:" + ",".join(missing)
                bb.post("BHV_ERROR", reason)
        if reason != self.allstop:
            bb.post("IVPHELM_ALLSTOP", reason)
            out.append(("IVPHELM_ALLSTOP", reason))
        if reason == "clear":
            self._no_decisions = 0
            self.allstop = reason
            h, s, d = sol.heading_deg, sol.speed_mps, sol.depth_m
            self._last = {"heading": h, "speed": s, "depth": d}
            if h is not None:
                bb.post("DESIRED_HEADING", h)
                out.append(("DESIRED_HEADING", h))
            if s is not None:
                bb.post("DESIRED_SPEED", s)
                out.append(("DESIRED_SPEED", s))
            if d is not None:
                bb.post("DESIRED_DEPTH", d)
                out.append(("DESIRED_DEPTH", d))
        else:
            grace = reason == "NothingToDo" or reason.startswith("MissingDecVars")
            self._no_decisions = self._no_decisions + 1 if grace else 0
            self.allstop = reason
            if grace and self._no_decisions == 1:
                h, s, d = self._last["heading"], self._last["speed"], self._last["depth"]
            else:
                h, s, d = 0.0, 0.0, 0.0
                self._last = {"heading": h, "speed": s, "depth": d}
                for key in ("heading", "speed", "depth"):
                    bb.post(DECISION_VARS[key], 0.0)
                    out.append((DECISION_VARS[key], 0.0))
        errors = ()
        if bhv_errors or nan_errors:
            errors = tuple(bhv_errors) + tuple(nan_errors)
        if reason.startswith("MissingDecVars"):
            errors += (reason,)
        return _decision(time_s, self.iteration, h, s, d, reason, tuple(out), states, mode_vals, errors)

    def _emit(self, out: list, var: str, val, repeatable: bool, key=None) -> None:
        """Non-repeatable posts leave the helm only when their value changes for that behaviour
        and variable (pHelmIvP's detectChangeOnKey)."""
        if not repeatable:
            k = key or var
            if self._last_out.get(k, _UNSET) == val:
                return
            self._last_out[k] = val
        out.append((var, val))

    def to_bhv(self) -> str:
        """This helm's configuration as MOOS `.bhv` text."""
        from behaviors.bhv import write_bhv
        return write_bhv(self)
