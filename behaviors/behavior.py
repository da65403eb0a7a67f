"""The behaviour base class: IvPBehavior's parameters, run states, flags, durations and updates.

A behaviour is configured with MOOS parameter strings (`set_param("speed", "1.2")`), from a
`.bhv` block or from Python (`Waypoint(name="survey", points=[(0, 0), (50, 0)], speed=1.5)`;
Python values are turned into the same strings, so both paths behave identically and a
programmatic behaviour writes back out as `.bhv`).

Each helm iteration `iterate()` reproduces pHelmIvP's BehaviorSet::produceOF:
  updates -> duration reset -> runnable? (completed / idle / running)
  idle:    idleflag + inactiveflag on entering idle (also on the very first iteration)
  running: onRunState(); runflag on idle->running; runxflag every running iteration;
           activeflag when it starts producing an objective, inactiveflag when it stops
  completed: endflag (posted by set_complete, repeatable); perpetual behaviours reset instead.
Durations count helm time (the time the helm is given, never the wall clock).
"""

from __future__ import annotations

import math
import re

from fleetplan.errors import UserError

from behaviors.blackboard import Blackboard, auto_value, format_value, is_number
from behaviors.logic import Condition
from behaviors.objective import Domain, Objective

FLAG_KINDS = ("runflag", "runxflag", "activeflag", "inactiveflag", "idleflag", "endflag",
              "spawnflag", "spawnxflag", "configflag")
_FLAG_ALIASES = {k.replace("flag", "_flag"): k for k in FLAG_KINDS}

# Parameters MOOS accepts that only affect displays, logging or multi-vehicle templating.
COSMETIC = {"visual_hints", "post_mapping", "build_info", "precision", "comms_policy",
            "efficiency_measure", "post_suffix", "bearing_lines", "bearing_line_config",
            "bearing_line_show", "no_alert_request", "verbose", "use_refinery", "check_plateaus",
            "check_validity", "pcheck_thresh", "nostarve", "no_starve", "on_no_contact_ok",
            "post_per_contact_info", "match_type", "ignore_type", "match_group", "ignore_group",
            "ignore_name", "match_name", "exit_on_filter_group", "decay", "extrapolate",
            "time_on_leg", "can_disable", "templating", "contact_type_required", "max_spawnings",
            "draw_path_loop", "wpt_status_var", "wpt_index_var", "cycle_index_var", "ipf_type"}


def parse_bool(value: str) -> bool | None:
    v = value.strip().lower()
    if v in ("true", "yes", "1", "on"):
        return True
    if v in ("false", "no", "0", "off"):
        return False
    return None


def param_number(value: str, lo: float | None = 0.0) -> float:
    """A numeric parameter (MOOS isNumber), clipped below at `lo` (None: no clip) as vclip_min."""
    if not is_number(value):
        raise ValueError("not a number")
    x = float(value)
    return x if lo is None else max(lo, x)


def to_param_text(value) -> str:
    """A Python value as MOOS parameter text: points as `x,y:x,y`, booleans as true/false."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return format_value(float(value))
    if isinstance(value, (list, tuple)) and value and isinstance(value[0], (list, tuple)):
        return ":".join(",".join(format_value(float(c)) for c in p) for p in value)
    if isinstance(value, (list, tuple)) and value and all(isinstance(c, (int, float)) for c in value):
        return ",".join(format_value(float(c)) for c in value)
    return str(value)


class Flag:
    """`VAR = value [if] CONDITION` posted on a state change; the value may hold macros."""
    __slots__ = ("var", "value", "raw", "has_macro", "condition")

    def __init__(self, raw: str) -> None:
        self.condition = None
        body = raw
        if "[if]" in raw:
            body, _, cond = raw.rpartition("[if]")
            if cond.strip():
                self.condition = Condition(cond.strip())
        var, sep, val = body.partition("=")
        var = var.split("@", 1)[0]          # a destination tag (VAR@all) posts locally here
        var, val = var.strip(), val.strip()
        if not sep or not var or " " in var or val == "":
            raise ValueError(f"a flag needs VAR = value, got '{raw}'")
        self.var, self.raw = var, raw.strip()
        self.value = auto_value(val)
        self.has_macro = isinstance(self.value, str) and ("$[" in self.value or "$(" in self.value)


class Behavior:
    """Base class; subclasses set `kind` (e.g. "BHV_Waypoint") and implement `on_run_state`."""

    kind = "BHV_Behavior"
    #: the decision variables this behaviour can decide (for documentation and `check`)
    decides: tuple[str, ...] = ()
    default_duration = -1.0

    def __init__(self, name: str | None = None, **params) -> None:
        self.name = name or self.kind.replace("BHV_", "").lower()
        self.pwt = 100.0
        self.conditions: list[Condition] = []
        self.flags: dict[str, list[Flag]] = {k: [] for k in FLAG_KINDS}
        self.update_var = ""
        self.perpetual = False
        self.duration = self.default_duration
        self.duration_idle_decay = True
        self.duration_status = ""
        self.duration_reset_var = ""
        self.duration_reset_val = ""
        self.config: list[tuple[str, str]] = []   # (param, text) as given, for writing .bhv
        self.source: tuple[str, int] | None = None
        # run-time state
        self.state = ""                 # "", idle, running, active, completed
        self.completed = False
        self.state_ok = True
        self.iteration = 0
        self.helm_iteration = 0
        self.time_s = 0.0
        self.bb: Blackboard | None = None
        self.domain: Domain | None = None
        self.osx = self.osy = self.osh = self.osv = self.osd = 0.0
        self.time_of_creation: float | None = None
        self._posts: list[tuple[str, object, bool]] = []
        self._update_seq = 0
        self._prev_update = ""
        self.good_updates = 0
        self.bad_updates = 0
        self._dur_started = False
        self._dur_start = -1.0
        self._dur_idle = 0.0
        self._dur_running = 0.0
        self._dur_prev_time = 0.0
        self._dur_prev_state = ""
        self._dur_reset_pending = False
        self._dur_reset_stamp = -1.0
        self._macro_ctr = 0
        self._config_posted = False
        for k, v in params.items():
            values = v if (isinstance(v, (list, tuple)) and k in _REPEATABLE) else [v]
            for one in values:
                self.configure(k, to_param_text(one))

    # -- configuration ---------------------------------------------------------------------
    def configure(self, param: str, value: str, *, path: str | None = None,
                  line: int | None = None) -> None:
        """Set one parameter as a .bhv line would; bad values raise UserError naming it."""
        p = param.strip().lower().lstrip("_")
        if p == "name":
            if not re.fullmatch(r"[A-Za-z0-9_\-\[\]()#@+.$]+", value.strip()):
                raise UserError(f"bad behaviour name '{value}'", path=path, line=line, key="name")
            self.name = value.strip()
            self.config.append(("name", value.strip()))
            return
        try:
            ok = self.set_param(p, value)
        except UserError as exc:
            raise UserError(exc.message, path=path or exc.path, line=line or exc.line, key=param) from None
        except (ValueError, IndexError) as exc:
            raise UserError(f"bad value '{value}' for {self.kind} parameter '{param}': {exc}",
                            path=path, line=line, key=param) from None
        if not ok:
            if p in COSMETIC:
                ok = True
            else:
                raise UserError(f"{self.kind} '{self.name}' does not take parameter '{param}' "
                                f"(or not the value '{value}')", path=path, line=line, key=param)
        self.config.append((param.strip(), value.strip()))

    def set_param(self, param: str, value: str) -> bool:
        """Subclasses handle their own parameters first, then defer to this (IvPBehavior's)."""
        value = value.strip()
        if param in ("pwt", "priwt", "priority"):
            if not is_number(value) or float(value) < 0:
                return False
            self.pwt = float(value)
            return True
        if param == "condition":
            self.conditions.append(Condition(value.replace(",", "=")))
            return True
        kind = _FLAG_ALIASES.get(param, param)
        if kind in self.flags:
            self.flags[kind].append(Flag(value))
            return True
        if param == "updates":
            self.update_var = value
            return True
        if param == "perpetual":
            self.perpetual = value.lower() == "true"
            return True
        if param == "duration":
            if value in ("no-time-limit", "-1"):
                self.duration = -1.0
                return True
            if not is_number(value) or float(value) < 0:
                return False
            self.duration = float(value)
            return True
        if param == "duration_idle_decay":
            b = parse_bool(value)
            if b is None:
                return False
            self.duration_idle_decay = b
            return True
        if param == "duration_status":
            self.duration_status = value
            return True
        if param == "duration_reset":
            var, _, val = value.partition("=")
            if not var.strip():
                return False
            self.duration_reset_var, self.duration_reset_val = var.strip(), val.strip()
            return True
        if param == "us":
            return True
        return False

    def on_set_param_complete(self) -> None:
        """Called after `updates` changed parameters."""

    # -- what the file uses ----------------------------------------------------------------
    def info_vars(self) -> list[str]:
        out: list[str] = []
        for c in self.conditions:
            out.extend(v for v in c.variables if v not in out)
        if self.update_var and self.update_var not in out:
            out.append(self.update_var)
        if self.duration_reset_var and self.duration_reset_var not in out:
            out.append(self.duration_reset_var)
        return out

    def posted_vars(self) -> list[str]:
        out: list[str] = []
        for flags in self.flags.values():
            out.extend(f.var for f in flags if f.var not in out)
        return out

    # -- posting ---------------------------------------------------------------------------
    def post(self, var: str, value, repeatable: bool = False) -> None:
        self._posts.append((var, value, repeatable))

    def post_error(self, msg: str) -> None:
        """MOOS postEMessage: a BHV_ERROR halts the helm this iteration (all-stop)."""
        self.post("BHV_ERROR", f"{self.name}: {msg}", True)
        self.state_ok = False

    def post_warning(self, msg: str) -> None:
        self.post("BHV_WARNING", f"{self.name}: {msg}", True)

    def macros(self) -> dict[str, str]:
        """Behaviour-specific `$(X)` macros for flags (Waypoint adds NX, NY, ...)."""
        return {}

    def expand(self, text: str) -> str:
        """MOOS macro expansion: `$[NAME]` and `$(NAME)` alike; `$[CTR]` counts its own uses."""
        if "$" not in text:
            return text
        if "CTR]" in text or "CTR)" in text:
            self._macro_ctr += 1
        vals = {"OSX": self.osx, "OSY": self.osy, "OSH": self.osh, "OSV": self.osv, "OSD": self.osd,
                "CTR": self._macro_ctr, "UTC": self.time_s, "BHVNAME": self.name, "BHVTYPE": self.kind,
                "PWT": self.pwt, "OWNSHIP": self.bb.ownship if self.bb else "",
                "DUR_RUN_TIME": self._dur_running, "DUR_IDLE_TIME": self._dur_idle}
        vals.update(self.macros())
        for k, v in vals.items():
            for tok in (f"$[{k}]", f"$({k})"):
                if tok in text:
                    text = text.replace(tok, _macro_text(v))
        return text

    def post_flags(self, kind: str, repeatable: bool = True) -> None:
        for f in self.flags[kind]:
            self.post_flag(f, repeatable)

    def post_flag(self, f: Flag, repeatable: bool = True) -> None:
        if f.condition is not None and not f.condition.evaluate(self.bb.get):
            return
        if f.has_macro:
            text = self.expand(f.value)
            self.post(f.var, float(text) if is_number(text) else text, repeatable)
        else:
            self.post(f.var, f.value, repeatable)

    def set_complete(self) -> None:
        self.post_flags("endflag", True)
        if not self.perpetual:
            self.completed = True

    # -- hooks -----------------------------------------------------------------------------
    def on_run_state(self) -> Objective | None:
        return None

    def on_idle_state(self) -> None:
        pass

    def on_complete_state(self) -> None:
        pass

    def on_idle_to_run_state(self) -> None:
        pass

    def on_run_to_idle_state(self) -> None:
        pass

    def on_inactive_state(self) -> None:
        pass

    def on_every_state(self, state: str) -> None:
        pass

    # -- helpers for subclasses --------------------------------------------------------------
    def update_platform(self) -> bool:
        """Read ownship nav (MOOS updatePlatformInfo); posts an error if X/Y/heading are missing."""
        bb = self.bb
        # the blackboard holds plain floats (or strings): a float read as it is, as `num` would
        vals = bb._vals
        x, y, h = vals.get("NAV_X"), vals.get("NAV_Y"), vals.get("NAV_HEADING")
        if type(x) is not float or type(y) is not float or type(h) is not float:
            x, y, h = bb.num("NAV_X"), bb.num("NAV_Y"), bb.num("NAV_HEADING")
        if x is None or y is None:
            self.post_error("No ownship X/Y info in info_buffer.")
            return False
        if h is None:
            self.post_error("No ownship heading info in info_buffer.")
            return False
        self.osx, self.osy, self.osh = x, y, h % 360.0
        v, d = vals.get("NAV_SPEED"), vals.get("NAV_DEPTH")
        self.osv = v if type(v) is float else bb.num("NAV_SPEED", 0.0)
        self.osd = d if type(d) is float else bb.num("NAV_DEPTH", 0.0)
        return True

    # -- the per-iteration state machine (BehaviorSet::produceOF) ----------------------------
    def attach(self, bb: Blackboard, domain: Domain, time_s: float) -> None:
        self.bb, self.domain = bb, domain
        self.time_of_creation = time_s
        self.time_s = time_s
        if self.update_var:
            bb.watch(self.update_var)
        nav = bb.num("NAV_X"), bb.num("NAV_Y")
        if nav[0] is not None and nav[1] is not None:
            self.osx, self.osy = nav

    def iterate(self, time_s: float, helm_iteration: int) -> Objective | None:
        if self.state == "idle" and self._idle_is_bookkeeping() and not self.check_conditions():
            # idle and staying so (its conditions still fail): of the full pass below only
            # the bookkeeping has an effect (no flags, no hooks, no updates to read)
            self._posts = []
            self.time_s = time_s
            self.iteration += 1
            self.helm_iteration = helm_iteration
            self.state_ok = True
            self._update_state_durations("idle")
            return None
        self._posts = []
        self.time_s = time_s
        self.iteration += 1
        self.helm_iteration = helm_iteration
        self.state_ok = True
        old = self.state
        flags = self.flags
        # (the `if`s in front of calls skip calls that would return at once)
        if self.update_var and self._unread_updates() and self.check_updates():
            self.on_set_param_complete()
        if self.duration_reset_var:
            self.check_duration_reset()
        new = self.is_runnable()
        self.on_every_state(new)
        if new == "completed":
            self.on_complete_state()
        if not self._config_posted:
            self.post_flags("configflag", False)
            self._config_posted = True
        obj = None
        if new == "idle":
            if old != "idle":
                self.post_flags("idleflag")
                self.post_flags("inactiveflag")
            if old in ("running", "active"):
                self.on_run_to_idle_state()
            self.on_idle_state()
            self._update_state_durations("idle")
        elif new == "running":
            if self.duration_status:
                self._post_duration_status()
            if old == "idle":
                self.on_idle_to_run_state()
            obj = self.on_run_state()
            if old in ("idle", "") and flags["runflag"]:
                self.post_flags("runflag")
            if flags["runxflag"]:
                self.post_flags("runxflag")
            if obj is not None and obj.pwt <= 0:
                obj = None
            if obj is not None:
                if old != "active" and flags["activeflag"]:
                    self.post_flags("activeflag")
                new = "active"
            else:
                if old == "active":
                    self.post_flags("inactiveflag")
                self.on_inactive_state()
            self._update_state_durations("running")
        # idle (conditions false) stays idle within the iteration: the blackboard does not
        # change while behaviours run, so only a behaviour that completed needs the re-check.
        # Nor can a running one complete here without a duration (or a reset due): its
        # re-check would only re-read the conditions it has just read
        if self.completed or (new != "idle" and self._recheck_can_complete()
                              and self.is_runnable() == "completed"):
            new = "completed"
            self.on_complete_state()
        if self.iteration == 1:
            self.post_flags("spawnxflag")
        self.state = new
        return obj

    def _recheck_can_complete(self) -> bool:
        """Whether `is_runnable` could say "completed" (or do anything) for a behaviour that
        is not complete: only through its duration or a duration reset due."""
        return self.duration != -1 or self._dur_reset_pending

    def _unread_updates(self) -> bool:
        """Posts to the `updates` variable this behaviour has not read yet (when none,
        `check_updates` would find nothing and leave its sequence number as it is)."""
        hist = self.bb._hist.get(self.update_var)
        return bool(hist) and hist[-1][0] != self._update_seq

    def _idle_is_bookkeeping(self) -> bool:
        """`_idle_is_quiet`, or quiet but for an `updates` variable with nothing new on it:
        its idle iteration reads nothing either."""
        if self.update_var:
            if self.bb is None or self._unread_updates():
                return False
            return self._idle_is_quiet(ignore_updates=True)
        return self._idle_is_quiet()

    def _idle_is_quiet(self, ignore_updates: bool = False) -> bool:
        """An idle iteration of this behaviour does nothing but count: no `updates` or
        duration-reset variable to read, no idle hooks, past its first iteration, not
        complete (see `iterate`)."""
        return ((ignore_updates or not self.update_var) and not self.duration_reset_var and not self.completed
                and self._config_posted and self.iteration >= 1 and self.bb is not None
                and type(self).on_idle_state is Behavior.on_idle_state
                and type(self).on_every_state is Behavior.on_every_state)

    def check_conditions(self) -> bool:
        # A condition is a pure function of the values of the variables it names: the result
        # is kept until one of them changes (an idle behaviour's conditions are otherwise
        # re-parsed and compared at every helm iteration, most of an idle set's cost). Nothing
        # posted to the blackboard since the last look (its post counter unchanged, as between
        # the two looks of one iteration): the same result without reading the values.
        conds = self.conditions
        if not conds:
            return True
        bb = self.bb
        cache = self.__dict__.get("_cond_cache")
        if cache is None or cache[0] != len(conds):
            names = tuple(dict.fromkeys(v for c in conds for v in c.variables))
            cache = [len(conds), names, None, False, -1, None]
            self._cond_cache = cache
        elif cache[4] == bb._seq and cache[5] is bb:
            return cache[3]
        key = tuple(map(bb._vals.get, cache[1]))   # the blackboard's values, read in C
        if key != cache[2]:
            cache[2] = key
            cache[3] = all(c.evaluate(bb.get) for c in conds)
        cache[4], cache[5] = bb._seq, bb
        return cache[3]

    def is_runnable(self) -> str:
        if self.completed:
            return "completed"
        if not self.check_conditions():
            return "idle"
        if self._dur_reset_pending:
            self.duration_reset()
        if self.duration != -1 and self.duration_exceeded():   # (without one it returns False)
            self.set_complete()
            if self.perpetual:
                self._dur_reset_pending = True
            else:
                return "completed"
        return "running"

    def check_updates(self) -> bool:
        if not self.update_var:
            return False
        values, self._update_seq = self.bb.posts_since(self.update_var, self._update_seq)
        made = False
        for raw in values:
            text = raw if isinstance(raw, str) else format_value(raw)
            low = text.lower()
            if not (("toggle" in low or "engage" in low or "mod" in low)
                    or (text != "" and text != self._prev_update)):
                continue
            pairs = [p for p in text.split("#")]
            parsed = []
            for pair in pairs:
                param, _, value = pair.partition("=")
                parsed.append((param.strip().lower(), value.strip()))
            if any(p == "name" and v != self.name for p, v in parsed):
                continue
            bad = []
            for param, value in parsed:
                if param == "name" or param == "":
                    continue
                try:
                    ok = self.set_param(param.lstrip("_"), value) or param in COSMETIC
                except (UserError, ValueError, IndexError):
                    ok = False
                if not ok:
                    bad.append(param)
            if bad:
                self.bad_updates += 1
                msg = f"Faulty update for behavior: {self.name}. Bad parameter(s): {','.join(bad)}"
                self.post("BHV_WARNING", msg, True)
            else:
                made = True
                self.good_updates += 1
                self._prev_update = text
        return made

    def check_duration_reset(self) -> None:
        var = self.duration_reset_var
        if not var or not self.bb.has(var):
            return
        v = self.bb.get(var)
        want = self.duration_reset_val
        hit = (want == "" or (isinstance(v, str) and v == want)
               or (isinstance(v, float) and is_number(want) and float(want) == v))
        if not hit:
            return
        stamp = self.bb.post_time(var)
        if self._dur_reset_stamp == -1.0 or stamp > self._dur_reset_stamp:
            self._dur_reset_stamp = stamp
            self.duration_reset()

    def duration_reset(self) -> None:
        self._dur_reset_pending = False
        self._dur_started = False
        self._dur_start = -1.0
        self._dur_idle = 0.0
        self._dur_running = 0.0
        if self.duration_status:
            self.post(self.duration_status, self.duration)

    def duration_exceeded(self) -> bool:
        if self.duration == -1:
            return False
        now = self.time_s
        elapsed = 0.0
        if not self._dur_started:
            self._dur_started = True
            self._dur_start = now
            self._dur_idle = 0.0
        else:
            elapsed = now - self._dur_start
        if not self.duration_idle_decay:
            elapsed -= self._dur_idle
        if self.duration_status:
            self.post(self.duration_status, max(0.0, self.duration - elapsed))
        return elapsed >= self.duration

    def duration_remaining(self) -> float | None:
        if self.duration == -1:
            return None
        if not self._dur_started:
            return self.duration
        elapsed = self.time_s - self._dur_start
        if not self.duration_idle_decay:
            elapsed -= self._dur_idle
        return max(0.0, self.duration - elapsed)

    def _post_duration_status(self) -> None:
        if self.duration_status:
            rem = self.duration_remaining()
            if rem is not None:
                self.post(self.duration_status, rem)

    def _update_state_durations(self, state: str) -> None:
        now = self.time_s
        if self._dur_prev_state == "":
            self._dur_prev_state, self._dur_prev_time = state, now
            return
        dt = now - self._dur_prev_time
        if state == "idle":
            self._dur_idle += dt
        elif state == "running":
            self._dur_running += dt
        self._dur_prev_time, self._dur_prev_state = now, state

    # -- writing -------------------------------------------------------------------------
    def to_bhv(self) -> str:
        lines = [f"Behavior = {self.kind}", "{"]
        keys = [k for k, _ in self.config]
        if "name" not in keys:
            lines.append(f"  name = {self.name}")
        for k, v in self.config:
            lines.append(f"  {k} = {v}")
        lines.append("}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<{self.kind} {self.name} {self.state or 'new'}>"


_REPEATABLE = set(FLAG_KINDS) | {"condition", "wptflag", "cycleflag", "visual_hints", "gateflag",
                                 "breached_poly_flag", "breached_time_flag", "breached_depth_flag"}


def _macro_text(v) -> str:
    """MOOS doubleToStringX(v, 2): two decimals, trailing zeros dropped."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if not math.isfinite(v):
            return str(v)
        t = f"{float(v):.2f}".rstrip("0").rstrip(".")
        return "0" if t in ("-0", "") else t
    return str(v)


def angle360(deg: float) -> float:
    return deg % 360.0


def rel_bearing_deg(x0: float, y0: float, x1: float, y1: float) -> float:
    """Compass bearing from (x0,y0) to (x1,y1), MOOS relAng: 0 = north (+y), 90 = east (+x)."""
    return math.degrees(math.atan2(x1 - x0, y1 - y0)) % 360.0
