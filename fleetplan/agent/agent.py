"""The vehicle agent: sensor readings -> on-board filter -> blackboard -> helm -> controllers -> actuators.

    agent = Agent("auv1", helm, driver, clock, nav=OnboardConfig(...), config=AgentConfig(...))
    while running:
        agent.step()            # reads the driver, runs what is due at clock.now(), commands it

It sees only `fleetplan.vehicle_io` (SensorReadings in through `driver.read()`, Actuators out
through `driver.command()`), the clock it is given, and messages handed to `receive()` (other
vehicles' reports, from the bus or the modem). It does not know whether the vehicle is real.

Rates (like MOOS apps' AppTick): the filter takes every reading as it comes; the helm runs at
`helm_hz`; the controllers at `control_hz` (eq. 1 depth, eq. 2 heading, speed -> RPM).
The helm decides a course over ground (behaviours steer at points); the agent turns it into a
heading through the water with the filter's current estimate (the crab angle), so a cross
current does not leave the vehicle off its lane by lead * current / speed.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field

import numpy as np

from fleetplan.agent.controllers import (DepthGains, DepthState, HeadingGains, RpmFit, SpeedGains,
                                         SpeedState, frozen_instance, depth_control, heading_control,
                                         speed_control)
from fleetplan.nav.onboard import OnboardConfig, OnboardFilter
from fleetplan.vehicle_io import Actuators, SensorReading, arrival_order

TWO_PI = 2.0 * math.pi
SHIP_FIT_DRIFT_FRAC = 0.05   # a fitted ship carried forward is off by this share of its run since the fit
NAV_LOG_COLUMNS = ("t", "north_m", "east_m", "depth_m", "heading_deg", "speed_mps", "water_speed_mps",
                   "current_north_mps", "current_east_mps", "north_std_m", "east_std_m", "heading_std_deg",
                   "speed_scale", "compass_bias_deg", "range_scale", "fixed")
HELM_LOG_COLUMNS = ("t", "leg", "course_deg", "heading_cmd_deg", "speed_cmd_mps", "depth_cmd_m", "allstop",
                    "ship_fix_age_s")


@dataclass(frozen=True)
class AgentConfig:
    helm_hz: float = 2.0
    control_hz: float = 4.0              # the sensors' rate (compass, depth, attitude, speed: 4 Hz)
    # the controllers act on the state this far ahead: a command computed from readings up to
    # t moves the actuators one control period later (compute, then the servos); None: one
    # control period (as sim_stub's dry runs model it, `World.latency_s`)
    actuation_delay_s: float | None = None
    nav_log_hz: float = 2.0
    depth: DepthGains = field(default_factory=DepthGains)
    heading: HeadingGains = field(default_factory=HeadingGains)
    speed: SpeedGains = field(default_factory=lambda: SpeedGains(kp_trim=0.3, ki_trim=0.02, max_trim_mps=0.3))
    rpm_fit: RpmFit = field(default_factory=RpmFit)
    current_compensation: bool = True
    max_crab_deg: float = 35.0
    ship_window_s: float = 25.0          # ship reports fitted together (see ShipFit)
    ship_max_gap_s: float = 60.0         # a fix older than this: the fit restarts from the next
    deploy_time_s: float | None = None   # post DEPLOY = true at this time (None: at once)
    # the ship's transponders (id, x to the bow, y to starboard, z down; m): the agent places
    # them from its fitted ship track for the filter (see `_place_ship_transponders`)
    ship_transponders: tuple[tuple[str, float, float, float], ...] = ()
    ship_transponder_max_age_s: float = 30.0   # no placement from a fit older than this
    ship_transponder_range_m: float = 400.0    # nor farther than this (grazing paths, multipath)

    @classmethod
    def for_vehicle(cls, params: dict, **kw) -> "AgentConfig":
        """Limits and the RPM fit from a vehicle model file's tables (missions/vehicles/*.toml)."""
        pr = params.get("propulsion", {})
        st = params.get("steering", {})
        dv = params.get("diving", {})
        fit = RpmFit(slope_mps_per_rpm=float(pr.get("speed_per_rpm", RpmFit.slope_mps_per_rpm)),
                     max_rpm=float(pr.get("max_rpm", RpmFit.max_rpm)))
        dg = DepthGains(max_elevator_rad=min(DepthGains.max_elevator_rad,
                                             float(dv.get("max_elevator_rad", math.inf))))
        hg = HeadingGains(max_rudder_rad=min(HeadingGains.max_rudder_rad,
                                             float(st.get("max_rudder_rad", math.inf))))
        return cls(rpm_fit=fit, depth=kw.pop("depth", dg), heading=kw.pop("heading", hg), **kw)


class ShipFit:
    """The ship's reported track, smoothed and carried forward: a constant-turn model fitted to
    the reports of the last `window_s`.

    The reports carry metres of GPS noise and arrive seconds late; the lane and the ship's
    transponders are drawn from them, so a raw report extrapolated is not good enough. The
    heading is fitted as h(t) = h1 + r (t - t1) (the gyro's reports, turn rate r); the velocity
    lies along it at a constant speed v, so every report satisfies p_i = p1 + v D_i with D_i the
    unit-speed displacement along the fitted headings from t1 back to t_i: a linear least-squares
    problem in (p1, v). A straight run is r = 0; a turn is followed without lag. A speed change
    (the ship stopping, getting under way) leaves residuals the model cannot absorb: the fit is
    then not `steady` and the last reports alone are used.
    """

    def __init__(self, window_s: float, max_gap_s: float, max_rms_m: float = 1.5, jump_m: float = 4.0) -> None:
        self.window_s, self.max_gap_s, self.max_rms_m, self.jump_m = window_s, max_gap_s, max_rms_m, jump_m
        self.rows: list[tuple[float, float, float, float]] = []   # t, north, east, heading rad
        self._fit = None
        self._fit_n = None
        self.steady = False
        self.turn_rate = 0.0
        self.rms_m = 0.0          # the fit's residual per report (GPS noise, unmodelled motion)

    def add(self, t: float, north: float, east: float, heading_deg: float) -> None:
        if self.rows and t <= self.rows[-1][0]:
            return
        if self.rows and t - self.rows[-1][0] > self.max_gap_s:
            self.rows.clear()
        if self.steady and len(self.rows) >= 3:
            # a report far from where the model puts the ship: it changed speed (stopped, got
            # under way); the reports before say nothing about what it does now
            p = self.predict(t)
            if p is not None and math.hypot(north - p[0], east - p[1]) > self.jump_m:
                self.rows.clear()
                self.steady = False
                self._fit = None
        self.rows.append((t, north, east, math.radians(heading_deg)))
        while self.rows and self.rows[0][0] < t - self.window_s:
            self.rows.pop(0)

    def fit(self) -> tuple[float, float, float, float, float] | None:
        """(t, north, east, heading_deg, speed_mps) at the latest report, or None."""
        if not self.rows:
            return None
        key = (len(self.rows), self.rows[-1][0])
        if self._fit is not None and self._fit_n == key:
            return self._fit
        if len(self.rows) < 3:
            self.steady = False
        out = self._fit_rows(self.rows)
        if out[6] > self.max_rms_m and len(self.rows) > 3:
            out = self._fit_rows(self.rows[-3:])
        self.steady = len(self.rows) >= 3 and out[6] <= self.max_rms_m
        self.turn_rate = out[5]
        self.rms_m = out[6]
        self._fit, self._fit_n = out[:5], key
        return self._fit

    def predict(self, t: float) -> tuple[float, float, float] | None:
        """(north, east, heading rad) at time t from the fit (t at or after the last report)."""
        fit = self.fit()
        if fit is None:
            return None
        t1, n1, e1, hd, v = fit
        h1 = math.radians(hd)
        dn, de = _arc(h1, self.turn_rate, t - t1)
        return n1 + v * dn, e1 + v * de, h1 + self.turn_rate * (t - t1)

    @staticmethod
    def _fit_rows(rows):
        """`_fit_window` of the reports `rows`, remembered by their exact bits: the agents of one
        process (the in-process dry run flies seven) hear the same ship reports, and a window
        they share is fitted once rather than once per agent (a pure function of the rows)."""
        a = np.asarray(rows, float)
        key = a.tobytes()
        out = _FITS.get(key)
        if out is None:
            out = ShipFit._fit_window(a, rows)
            if len(_FITS) >= _FITS_MAX:
                _FITS.clear()
            _FITS[key] = out
        return out

    @staticmethod
    def _fit_window(a: np.ndarray, rows):
        """The fit of the class doc on the reports `rows` (`a`: the same as an array)."""
        k = len(rows)
        t, n, e = a[:, 0], a[:, 1], a[:, 2]
        h = _unwrap(a[:, 3], [r[3] for r in rows])
        t1 = t[-1]
        if k >= 3 and t1 - t[0] >= 5.0:
            A = np.column_stack([np.ones(k), t - t1])
            (h1, r), *_ = np.linalg.lstsq(A, h, rcond=None)
        else:
            h1, r = float(np.arctan2(np.sin(h).mean(), np.cos(h).mean())), 0.0
        hd = math.degrees(h1) % 360.0
        if k < 2:
            return (t1, n[-1], e[-1], hd, 0.0, 0.0, 0.0)
        dn, de = _arc(h1, r, t - t1)                    # unit-speed displacement from t1 to t_i
        # unknowns n1, e1, v: [n_i; e_i] = [n1; e1] + v [dn_i; de_i]
        M = np.zeros((2 * k, 3))
        M[:k, 0] = 1.0
        M[k:, 1] = 1.0
        M[:k, 2] = dn
        M[k:, 2] = de
        y = np.concatenate([n, e])
        sol, *_ = np.linalg.lstsq(M, y, rcond=None)
        res = y - M @ sol
        rms = float(np.sqrt((res ** 2).sum() / k))
        return (t1, float(sol[0]), float(sol[1]), hd, float(sol[2]), float(r), rms)


_FITS: dict = {}      # exact bytes of a window of ship reports -> its fit (see `ShipFit._fit_rows`)
_FITS_MAX = 64


def _unwrap(h: np.ndarray, h_list: list) -> np.ndarray:
    """np.unwrap(h) (`h_list`: the same angles as floats), bit for bit. Between two reports
    a ship turns by far less than pi: no correction is due, and np.unwrap then returns h[0]
    and each later h[i] plus its zero correction (+0.0), which this does without np.unwrap's
    dozen array operations on a handful of values."""
    if all(abs(b - a) < math.pi for a, b in zip(h_list, h_list[1:])):
        out = h + 0.0
        out[0] = h_list[0]
        return out
    return np.unwrap(h)


def _arc(h1: float, r: float, dt):
    """Displacement (north, east) at unit speed over dt from heading h1 turning at r rad/s."""
    if isinstance(dt, float):
        # one time (the fit carried forward): math's sine and cosine give numpy's values on
        # a float, without a numpy scalar per operation
        if abs(r) < 1e-6:
            return math.cos(h1) * dt, math.sin(h1) * dt
        return (math.sin(h1 + r * dt) - math.sin(h1)) / r, -(math.cos(h1 + r * dt) - math.cos(h1)) / r
    dt = np.asarray(dt, float)
    if abs(r) < 1e-6:
        return np.cos(h1) * dt, np.sin(h1) * dt
    return (np.sin(h1 + r * dt) - np.sin(h1)) / r, -(np.cos(h1 + r * dt) - np.cos(h1)) / r


_stream_of = operator.itemgetter(0)     # a column block's stream


def _without_beacons(block, ids) -> tuple:
    """A "beacons" column block without the rows of the transponders `ids`."""
    stream, names, cols = block
    keep = [r for r, b in enumerate(cols[names.index("beacon")]) if b not in ids]
    if len(keep) == len(cols[0]):
        return block
    return stream, names, [[c[r] for r in keep] for c in cols]


class Agent:
    def __init__(self, name: str, helm, driver, clock, *, nav: OnboardConfig | None = None,
                 config: AgentConfig | None = None, origin=None, staging=None) -> None:
        self.name = name
        self.helm = helm
        self.driver = driver
        self.clock = clock
        self.cfg = config or AgentConfig()
        self.staging = staging          # e.g. fleetplan.agent.mission.LegStaging: .sync() after each helm step
        self._est = None
        self._est_state = None
        self._undecided = 0
        self.filter = OnboardFilter(nav or OnboardConfig(), origin=origin)
        self._helm_dt = 1.0 / self.cfg.helm_hz
        self._ctl_dt = 1.0 / self.cfg.control_hz
        self._log_dt = 1.0 / self.cfg.nav_log_hz
        self._next_helm = -math.inf
        self._next_ctl = -math.inf
        self._next_log = -math.inf
        self._last_ctl_t: float | None = None
        self._depth_m = 0.0
        self._pitch = 0.0
        self._yaw_rate = 0.0
        self._pitch_rate = 0.0
        d = self.cfg.actuation_delay_s
        self._delay_s = 1.0 / self.cfg.control_hz if d is None else float(d)
        self._dstate = DepthState()
        self._sstate = SpeedState()
        self._desired: tuple[float, float, float] | None = None   # course deg, speed, depth
        self._heading_cmd = 0.0
        self._allstop = "clear"
        self.deployed = False
        self.done = False
        self.actuators = Actuators()
        self.ship = ShipFit(self.cfg.ship_window_s, self.cfg.ship_max_gap_s)
        self._ship_posted_t = None
        self.nav_log: list[tuple] = []
        self.helm_log: list[tuple] = []
        self.events: list[tuple[float, str]] = []   # (t, what): faults and mission milestones
        self._errors_seen: set = set()
        self._own_tps = {tp[0] for tp in self.cfg.ship_transponders}

    # -- inputs -----------------------------------------------------------------------------
    def receive(self, reading: SensorReading) -> None:
        """A message from outside the vehicle (another vehicle's report, an operator's post)."""
        stream, row = reading
        if stream == "node_report":
            if str(row.get("name", "")) == self.name:
                return
            self.helm.bb.set_contact(str(row["name"]), float(row["east_m"]), float(row["north_m"]),
                                     float(row["heading_deg"]), float(row["speed_mps"]),
                                     float(row.get("depth_m", 0.0)), float(row["t"]))
        elif stream == "post":
            self.helm.post(str(row["var"]), row["value"])
        elif stream == "ship":
            self._on_ship(row)
        else:
            self.filter.process(reading)

    def _on_ship(self, row: dict) -> None:
        self._fit_ship(row)
        self.filter.process(SensorReading("ship", row))

    def _fit_ship(self, row: dict) -> None:
        self.ship.add(float(row["t"]), float(row["north_m"]), float(row["east_m"]), float(row["heading_deg"]))

    def _read(self) -> None:
        take = getattr(self.driver, "take", None)
        if take is not None:     # a driver that hands over columns (the simulator's)
            self._read_columns(take())
            return
        filt = self.filter
        own = self._own_tps
        imu = filt.integrate_imu
        for reading in self.driver.read():
            stream = reading.stream
            if stream == "imu":      # half the readings: straight to the gyro integration
                row = reading.row
                imu(float(row["t"]), row)
                self._yaw_rate = row["wz"]
                self._pitch_rate = row.get("wy", 0.0)
                continue
            if stream == "ship":
                self._on_ship(reading.row)
                continue
            if stream == "beacons" and own and reading.row["beacon"] in own:
                continue     # placed by this agent from its ship fit instead
            filt.process(reading)
            if stream == "depth":
                self._depth_m = reading.row["depth_m"]
            elif stream == "attitude":
                self._pitch = math.radians(reading.row["pitch_deg"])

    def _read_columns(self, blocks: list) -> None:
        """`_read` from column blocks [(stream, column names, columns)]: the filter takes them
        whole (`OnboardFilter.process_columns`, no reading built per row); what the agent keeps
        for itself is taken from the same arrival order."""
        streams = list(map(_stream_of, blocks))     # (a comprehension costs a frame per call)
        own = self._own_tps
        if own and "beacons" in streams:      # placed by this agent from its ship fit instead
            blocks = [_without_beacons(b, own) if b[0] == "beacons" else b for b in blocks]
        arrival = arrival_order(blocks)
        self.filter.process_columns(blocks, arrival)
        order, owner, first = arrival
        if "ship" in streams:        # the ship's fit, report after report as they arrived
            for k in order:
                b = owner[k]
                if streams[b] == "ship":
                    _, names, cols = blocks[b]
                    self._fit_ship(dict(zip(names, [c[k - first[b]] for c in cols])))
        # the controllers' latest yaw rate, depth and pitch: the last of each to arrive
        want = {"imu", "depth", "attitude"}.intersection(streams)
        for k in reversed(order):
            if not want:
                break
            b = owner[k]
            stream = streams[b]
            if stream in want:
                want.discard(stream)
                _, names, cols = blocks[b]
                r = k - first[b]
                if stream == "imu":
                    self._yaw_rate = cols[names.index("wz")][r]
                    self._pitch_rate = cols[names.index("wy")][r] if "wy" in names else 0.0
                elif stream == "depth":
                    self._depth_m = cols[names.index("depth_m")][r]
                else:
                    self._pitch = math.radians(cols[names.index("pitch_deg")][r])

    # -- the loop ---------------------------------------------------------------------------
    def step(self) -> Actuators:
        """Take the readings that arrived, run the helm and the controllers if due, command."""
        now = self.clock.now()
        self._read()
        if not self.deployed and (self.cfg.deploy_time_s is None or now >= self.cfg.deploy_time_s) \
                and self.estimate() is not None:
            self.helm.post("DEPLOY", "true")
            self.deployed = True
            self.events.append((now, "deployed"))
        if not self.deployed or self.done:
            return self.actuators
        if now >= self._next_helm - 1e-9:
            self._next_helm = max(self._next_helm + self._helm_dt, now + 0.5 * self._helm_dt) \
                if self._next_helm > -math.inf else now + self._helm_dt
            self._run_helm(now)
        if now >= self._next_ctl - 1e-9:
            self._next_ctl = max(self._next_ctl + self._ctl_dt, now + 0.5 * self._ctl_dt) \
                if self._next_ctl > -math.inf else now + self._ctl_dt
            self._control(now)
        if now >= self._next_log - 1e-9:
            self._next_log = now + self._log_dt
            self._log_nav()
        return self.actuators

    def _run_helm(self, now: float) -> None:
        helm, bb = self.helm, self.helm.bb
        est = self.estimate()
        if est is not None:
            bb.set_nav(est.east_m, est.north_m, est.heading_deg, est.water_speed_mps, self._depth_m)
        fit = self.ship.fit()
        if fit is not None and self.cfg.ship_transponders:
            self._place_ship_transponders(now, fit)
        if fit is not None and fit[0] != self._ship_posted_t:
            t, n, e, h, v = fit
            bb.post("SHIP_X", e)
            bb.post("SHIP_Y", n)
            bb.post("SHIP_HEADING", h)
            bb.post("SHIP_SPEED", v)
            bb.post("SHIP_TIME", t)
            self._ship_posted_t = t
        d = helm.step(now)
        if self.staging is not None:
            self.staging.sync()
        # one undecided iteration is the hand-over between legs (the helm keeps the last
        # desires for it, as MOOS does); only a second in a row is an event worth recording
        self._undecided = 0 if d.ok else self._undecided + 1
        if d.ok or self._undecided >= 2 or d.allstop == "BehaviorError":
            for err in d.errors:
                if err not in self._errors_seen:
                    self._errors_seen.add(err)
                    self.events.append((now, f"helm error: {err}"))
            if d.allstop != self._allstop:
                self.events.append((now, f"allstop: {d.allstop}"))
                self._allstop = d.allstop
        if bb.get("MISSION") == "complete" and not self.done:
            self.done = True
            self.events.append((now, "mission complete"))
            self._command(Actuators())
            return
        if d.ok and d.heading_deg is not None:
            self._desired = (d.heading_deg, d.speed_mps or 0.0, d.depth_m if d.depth_m is not None
                             else self._depth_m)
        elif not d.ok:
            self._desired = None
        leg = bb.num("LEG", 0.0) or 0.0
        age = (now - self._ship_posted_t) if self._ship_posted_t is not None else math.nan
        des = self._desired or (math.nan, 0.0, math.nan)
        self.helm_log.append((now, leg, des[0], self._heading_cmd, des[1], des[2],
                              0.0 if d.ok else 1.0, age))

    def _place_ship_transponders(self, now: float, fit) -> None:
        """The ship's transponders at `now`, from the straight-line fit of its reports.

        Each report reaches the vehicle seconds late (the modem's TDMA slot, the travel time)
        and carries metres of GPS noise; a transponder placed from the last two raw reports
        and extrapolated is metres off at the ship's speed, enough to pull the filter off
        by tens of metres. The fit over the last reports, carried to the present at the
        fitted speed, is the best causal guess; placing it at every helm tick gives the filter
        a track to interpolate at each reply's time."""
        age = now - fit[0]
        if age > self.cfg.ship_transponder_max_age_s or not self.ship.steady:
            # no placement: the filter finds the transponders stale and leaves their replies
            # out until the ship's motion fits the model again (replies from a misplaced
            # transponder would look short or long by the ship's unmodelled motion)
            return
        n, e, h = self.ship.predict(now)
        c, s = math.cos(h), math.sin(h)
        est = self.estimate()
        if est is not None and math.hypot(n - est.north_m, e - est.east_m) > self.cfg.ship_transponder_range_m:
            return
        filt = self.filter
        # how well the fit places the ship: its reports' residual averaged over the window,
        # plus a small share of the way it went since its last report (speed or turn changes)
        k = len(self.ship.rows)
        sigma = math.hypot(self.ship.rms_m / math.sqrt(max(k - 3, 1)),
                           SHIP_FIT_DRIFT_FRAC * fit[4] * max(age, 0.0))
        filt.place_beacons(float(now), [(tid, n + c * x - s * y, e + s * x + c * y, z, sigma)
                                        for tid, x, y, z in self.cfg.ship_transponders])

    def _control(self, now: float) -> None:
        last = self._last_ctl_t
        if last is None:
            dt = self._ctl_dt
        else:       # min(max(now - last, 1e-3), 1.0), as conditionals (see below)
            dt = now - last
            dt = 1e-3 if 1e-3 > dt else dt
            dt = 1.0 if 1.0 < dt else dt
        self._last_ctl_t = now
        if self._desired is None:
            # all-stop: motor off, rudder and elevator amidships (the vehicle floats up)
            self._command(Actuators())
            return
        course_deg, speed_ref, depth_ref = self._desired
        est = self.estimate()
        if est is None:
            self._command(Actuators())
            return
        cfg = self.cfg
        heading_ref = math.radians(course_deg)
        water = est.water_speed_mps
        if cfg.current_compensation and speed_ref > 0.2:
            # steer the heading whose water velocity plus the current makes good the course
            # (the limits as conditionals: max(a, b) is `b if b > a else a`, min(a, b) is
            # `b if b < a else a`, NaN and signed zeros included)
            c_perp = -est.current_north_mps * math.sin(heading_ref) + est.current_east_mps * math.cos(heading_ref)
            s = c_perp / (0.3 if 0.3 > speed_ref else speed_ref)
            s = s if s < 1.0 else 1.0
            s = s if s > -1.0 else -1.0
            lim = math.radians(cfg.max_crab_deg)
            crab = math.asin(s)
            crab = crab if crab < lim else lim
            crab = crab if crab > -lim else -lim
            heading_ref -= crab
        self._heading_cmd = math.degrees(heading_ref) % 360.0
        # eq. 1-2 on the state when the command will act (`actuation_delay_s` on): heading and
        # pitch run on at their gyro rates, depth at -u sin(pitch)
        lead = self._delay_s
        heading = math.radians(est.heading_deg) + self._yaw_rate * lead
        pitch = self._pitch + self._pitch_rate * lead
        depth = self._depth_m - water * math.sin(self._pitch) * lead
        rudder = heading_control(cfg.heading, heading_ref, heading, self._yaw_rate)   # eq. 2
        elevator, self._dstate = depth_control(cfg.depth, self._dstate, depth_ref, depth, pitch, dt)   # eq. 1
        measured = water if water > 0.05 else None
        rpm, self._sstate = speed_control(cfg.rpm_fit, cfg.speed, self._sstate, speed_ref, measured, dt)
        self._command(frozen_instance(Actuators, {"rpm": rpm, "rudder_rad": rudder,
                                                  "elevator_rad": elevator}))

    def _command(self, a: Actuators) -> None:
        self.actuators = a
        self.driver.command(a)

    def estimate(self):
        """The filter's estimate, computed once per filter state."""
        st = self.filter.state
        if st is not self._est_state:
            self._est_state = st
            self._est = self.filter.estimate()
        return self._est

    def _log_nav(self) -> None:
        est = self.estimate()
        if est is None:
            return
        self.nav_log.append((est.t, est.north_m, est.east_m, est.depth_m, est.heading_deg, est.speed_mps,
                             est.water_speed_mps, est.current_north_mps, est.current_east_mps,
                             est.north_std_m, est.east_std_m, est.heading_std_deg, est.speed_scale,
                             est.compass_bias_deg, est.range_scale, 1.0 if est.fixed else 0.0))

    # -- outputs ----------------------------------------------------------------------------
    def report(self) -> dict | None:
        """This vehicle's nav report (CONTRACTS.md's `nav` message fields), for the others."""
        est = self.estimate()
        if est is None:
            return None
        mode = "done" if self.done else ("allstop" if self._desired is None and self.deployed else
                                         ("active" if self.deployed else "idle"))
        return {"name": self.name, "t": self.clock.now(), "north": est.north_m, "east": est.east_m,
                "depth": self._depth_m, "heading_deg": est.heading_deg, "speed": est.speed_mps, "mode": mode}

    def nav_table(self) -> dict[str, np.ndarray]:
        a = np.asarray(self.nav_log, float).reshape(-1, len(NAV_LOG_COLUMNS))
        # the estimate can stand still between readings: keep rows in strictly increasing time
        if len(a):
            keep = np.concatenate([[True], np.diff(a[:, 0]) > 0])
            a = a[keep]
        return {c: a[:, i].copy() for i, c in enumerate(NAV_LOG_COLUMNS)}

    def helm_table(self) -> dict[str, np.ndarray]:
        a = np.asarray(self.helm_log, float).reshape(-1, len(HELM_LOG_COLUMNS))
        return {c: a[:, i].copy() for i, c in enumerate(HELM_LOG_COLUMNS)}
