"""The world a dry run flies in: vehicles, ship, water, magnetic field, sensors and acoustics.

    world = World.from_plan(plan, config, seed)      # or World.single(...) without a plan
    drivers = world.drivers()                        # name -> VehicleDriver (fleetplan.vehicle_io)
    drivers["auv1"].command(Actuators(rpm=1500))
    world.step(0.25); readings = drivers["auv1"].read()
    world.write_run(run_dir)                         # ship.csv, vehicles/<name>/ (+ truth.csv)

Dynamics run at a fixed step (`world.dt`, config `world.dt_s`); sensors are sampled
afterwards, in blocks, from the recorded states (interpolated to each sensor's own clock), so
the cost per sample is a few vectorised numpy operations over all vehicles at once. Every
component draws from its own Generator keyed by (seed, component name): a seed and the same
sequence of step/command calls reproduce a run exactly.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from fleetplan.csvio import write_csv
from fleetplan.errors import UserError
from fleetplan.geodesy import Origin, ned_to_geodetic
from fleetplan.geomag import earth_field_ned
from fleetplan.plan import parse_epoch
from fleetplan.vehicle_io import Actuators, SensorReading, readings_from
from fleetplan.vlog import VehicleLog, write_vlog
from sim_stub import acoustics, sensors
from sim_stub.acoustic_link import AcousticLink
from sim_stub.config import load_ship_model, load_sim_config, load_vehicle_params
from sim_stub.current import Current
from sim_stub.magnetics import (EarthField, ShipMagnet, VehicleMagnet, fluxgate_decimate, ned_to_body,
                                pilings_from_config, rot_body_to_ned_trig)
from sim_stub.ship import Lateness, Ship, _interp
from sim_stub.vehicle import (H_AD, H_AE, H_AN, H_CE, H_CN, H_D, H_DPITCH, H_DROLL, H_DYAW, H_E,
                              H_N, H_PITCH, H_ROLL, H_RPM, H_U, H_VD, H_VE, H_VN, H_YAW, AuvParams,
                              Fleet, body_rates_trig)

MAG_ROWS = (H_N, H_E, H_D, H_ROLL, H_PITCH, H_YAW, H_RPM)          # what the fluxgate needs
IMU_ROWS = (H_ROLL, H_PITCH, H_YAW, H_DROLL, H_DPITCH, H_DYAW, H_AN, H_AE, H_AD)
SHIP_REACH_M = 300.0   # beyond this a 60 m ship's field is under 0.3 nT
CLOSING_MPS = 10.0     # vehicle and ship approach each other no faster than this
ROW_INDEX: dict[tuple, np.ndarray] = {}   # rows tuple -> (1, R) index array for `World._interp`
NO_TIMES = np.zeros(0)                    # `World._times` when no sample falls in the interval (read only)
NO_TIMES.flags.writeable = False
# columns of `World.pending` (a ping's reply per row) after t0, vehicle, beacon, solve-no-earlier:
# what the ping fixes (`World._depart`): the vehicle at t0, when and where the reply leaves, t3 guessed
P_P0, P_T2, P_B2, P_T3 = slice(4, 7), 7, slice(8, 11), 11
PEND_COLS = 12
NED_COLS = np.array([H_N, H_E, H_D])     # rows of north, east, depth in the state history
KEEP_S = 30.0          # recent states kept for interpolation (longest acoustic round trip + margin)


try:   # the clip ufunc itself: np.clip's wrapper costs more than clipping a few values
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - another numpy layout
    def _clip(a, lo, hi):
        return np.minimum(np.maximum(a, lo), hi)


def _rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(name.encode())])


@dataclass(frozen=True)
class Beacon:
    id: str
    north_m: float = 0.0
    east_m: float = 0.0
    depth_m: float = 0.0
    ship_index: int | None = None     # None: fixed on the bottom; else a ship transponder


class SimDriver:
    """A vehicle's drivers as an agent sees them (fleetplan.vehicle_io.VehicleDriver)."""

    def __init__(self, world: "World", index: int, name: str) -> None:
        self.world, self.index, self.name = world, index, name

    def read(self) -> list[SensorReading]:
        return self.world._drain(self.index)

    def take(self) -> list[tuple[str, tuple, list]]:
        """The same readings as `read`, as the world's column blocks (`World._take`): for an
        agent whose filter takes them whole (`OnboardFilter.process_columns`), without one
        SensorReading and dict per row."""
        return self.world._take(self.index)

    def command(self, actuators: Actuators, t: float | None = None) -> None:
        """Actuators computed from the readings up to time `t` (default: the world's time now);
        they act from `t + world.latency_s` (`World._command`)."""
        self.world._command(self.index, actuators, t)


class World:
    def __init__(self, *, epoch: datetime, origin: Origin, names: list[str], config: dict | str | Path | None = None,
                 seed: int = 0, vehicle: str | Path | dict | None = None, ship: Ship | None = None,
                 fixed_beacons: list[Beacon] | None = None) -> None:
        cfg = config if isinstance(config, dict) else load_sim_config(config)
        self.cfg, self.seed, self.epoch, self.origin = cfg, int(seed), epoch, origin
        self.names = list(names)
        n = len(self.names)
        if n == 0:
            raise UserError("a world needs at least one vehicle")
        vp = vehicle if isinstance(vehicle, dict) else load_vehicle_params(vehicle or cfg["world"]["vehicle"])
        self.vehicle_params = vp
        self.auv = AuvParams.from_params(vp)
        self.dt = float(cfg["world"]["dt_s"])
        self.fleet = Fleet(n, self.auv, _rng(seed, "dynamics"), self.dt)
        self.current = Current.from_config(cfg["water"], _rng(seed, "current"))
        main = earth_field_ned(origin.lat, origin.lon, epoch)
        e = cfg["earth"]
        self.earth = EarthField(main, np.asarray(e["site_offset_nt"], float), e["drift_amplitude_nt"],
                                e["drift_period_s"], e["drift_rate_nt_per_h"],
                                float(_rng(seed, "earth").uniform(0, 2 * np.pi)))
        self.declination_deg = float(np.degrees(np.arctan2(main[1], main[0])))   # what vehicles believe
        self.lat_rad = np.radians(origin.lat)
        self.ship = ship
        self.ship_magnet = None
        if ship is not None:
            self.ship_magnet = ShipMagnet.from_model(load_ship_model(cfg["world"]["ship_model"]), ship.length_m)
        self.pilings = pilings_from_config(cfg["pilings"])
        beacons = list(fixed_beacons or []) + [
            Beacon(str(b["id"]), float(b["north_m"]), float(b["east_m"]), float(b["depth_m"]))
            for b in cfg["ranging"]["beacons"]]
        if ship is not None:
            beacons += [Beacon(str(tp["id"]), ship_index=k) for k, tp in enumerate(ship.transponders)]
        self.beacons = beacons
        self._beacon_ids = np.array([b.id for b in beacons], dtype=object)
        self._beacon_fixed = np.array([b.ship_index is None for b in beacons], bool)
        self._beacon_index = np.arange(len(beacons), dtype=float)     # a ping's rows, one per transponder
        self._beacon_pos = np.array([[b.north_m, b.east_m, b.depth_m] for b in beacons], float).reshape(-1, 3)
        self._beacon_lever = np.zeros((len(beacons), 3))      # ship frame, for the ship's transponders
        for j, b in enumerate(beacons):
            if b.ship_index is not None:
                tp = ship.transponders[b.ship_index]
                try:
                    self._beacon_lever[j] = (float(tp["x"]), float(tp["y"]), float(tp.get("z", 2.0)))
                except (KeyError, TypeError, ValueError):
                    raise UserError("needs numbers x, y (and z) in the ship frame, m",
                                    key=f"ship.transponders[{b.ship_index}]") from None
        self.c_water = float(cfg["water"]["sound_speed_mps"])
        self.c_assumed = float(round(self.c_water + cfg["ranging"]["sound_speed_error_mps"]
                                     * _rng(seed, "soundspeed").standard_normal(), 2))
        mrng = _rng(seed, "vehicle-magnetics")
        self.magnets = [VehicleMagnet.draw(vp["magnetic"], mrng) for _ in range(n)]
        self.errors = sensors.VehicleErrors.draw(n, cfg, _rng(seed, "sensor-errors"))
        self.rngs = {s: _rng(seed, s) for s in ("compass", "attitude", "depth", "speed", "imu", "gps",
                                                "mag", "mag-flicker", "ranges", "ship", "gaps")}
        fl = cfg["magnetometer"]
        a = np.exp(-1.0 / (fl["rate_hz"] * fl["flicker_tau_s"]))
        self.flicker_state = a * fl["flicker_nt"] * _rng(seed, "flicker0").standard_normal((1, n * 3))
        self.link = AcousticLink(["ship", *self.names], self.position, cfg["link"], seed, self.c_water)
        self._ripple = np.array([m.ripple_nt for m in self.magnets])
        self._vi_cache: dict[int, np.ndarray] = {}
        self.t = 0.0
        self.t_done = 0.0
        self.t_done_s = {s: 0.0 for s in self.SENSOR_STREAMS}
        self._reset_buffer(0.0)
        self.logs: list[dict[str, list[dict]]] = [dict() for _ in range(n)]
        self.block_logs: dict[str, list[tuple]] = {}    # stream -> [(ts, {col: (len(ts), n)})]
        self.queues: list[list[tuple[str, dict]]] = [[] for _ in range(n)]
        self.delayed: list[list[tuple[float, str, dict]]] = [[] for _ in range(n)]   # messages in flight
        self.deliver = set(cfg["world"]["deliver"])
        self.lost_at = np.full(n, np.inf)
        self._stopped = np.zeros(n, bool)
        # the agents' computation and actuation delay: a command computed from the readings up
        # to t acts from the first dynamics step at or after t + latency_s. Dry runs set it to
        # the agents' control period, as a real vehicle's one-sample computational delay; it is
        # what lets the world step to the next tick while the agents compute (`fleetplan.dryrun`).
        self.latency_s = 0.0
        self._held: list[tuple[float, int, Actuators]] = []     # (acts from, vehicle, actuators)
        self._next_act = np.inf
        self.pending = np.zeros((0, PEND_COLS))
        self._placer_all = None                # `_beacon_placer` of every transponder, made once
        self._next_ping = [-math.inf] * n      # per vehicle: no ping of its before this time (`_ranging`)
        self._last_path = np.full((n, len(beacons)), np.nan)     # the last solved path per (vehicle, transponder)
        self._last_path_t = np.full((n, len(beacons)), np.nan)
        self.gaps = [tuple(g) for g in cfg["magnetometer"]["gaps"]]
        self.ship_log: list[dict] = []
        self.beacons_sent = False
        self.next_ship_report = 0.0

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def from_plan(cls, plan, config: dict | str | Path | None = None, seed: int = 0,
                  vehicle: str | Path | dict | None = None) -> "World":
        """Vehicles at their first waypoints (pointing at the second), the ship on its track."""
        cfg = config if isinstance(config, dict) else load_sim_config(config)
        sc = cfg["ship"]
        gates = {p.index: p.t_gate for p in plan.passes}
        lateness = []
        for item in sc["late_s"]:
            k = int(item["pass"])
            if k not in gates:
                raise UserError(f"the plan has no pass {k}", key="ship.late_s")
            lateness.append(Lateness(gates[k], float(item["late_s"])))
        tps = tuple(dict(tp) for tp in plan.ship.get("transponders", ()))
        ship = Ship(plan.ship_track, tps, tuple(lateness), float(sc["speed_error"]), float(sc["wander_m"]),
                    float(sc["wander_period_s"]), float(sc["heading_wobble_deg"]),
                    _rng(seed, "ship-wander").uniform(0, 2 * np.pi, 6),
                    float(plan.ship.get("length_m", 60.0)))
        # the plan's own bottom transponders (its `range` table) are part of the world; a config
        # listing a transponder of the same id (the dry run's, or a moved one) takes precedence
        known = {str(b["id"]) for b in cfg["ranging"]["beacons"]}
        fixed = [b for b in plan_beacons(plan) if b.id not in known]
        world = cls(epoch=plan.epoch, origin=plan.origin, names=[v.name for v in plan.vehicles],
                    config=cfg, seed=seed, vehicle=vehicle, ship=ship, fixed_beacons=fixed)
        t0 = min(v.waypoints[0].t for v in plan.vehicles if v.waypoints)
        for i, v in enumerate(plan.vehicles):
            w0 = v.waypoints[0]
            w1 = v.waypoints[1] if len(v.waypoints) > 1 else w0
            hdg = np.arctan2(w1.east - w0.east, w1.north - w0.north)
            world.place(v.name, w0.north, w0.east, w0.depth, np.degrees(hdg))
        world.t = world.t_done = float(t0)
        world.t_done_s = {s: world.t for s in world.SENSOR_STREAMS}
        world._reset_buffer(world.t)
        world.next_ship_report = world.t
        return world

    @classmethod
    def single(cls, *, origin: Origin | None = None, epoch: datetime | None = None,
               config: dict | str | Path | None = None, seed: int = 0, name: str = "auv1",
               north_m: float = 0.0, east_m: float = 0.0, depth_m: float = 0.0, heading_deg: float = 0.0,
               speed_mps: float = 0.0, ship: Ship | None = None,
               vehicle: str | Path | dict | None = None) -> "World":
        """One vehicle, no plan: a test course with fixed transponders and pilings from `config`
        (origin and epoch default to its [site], the paper's Bayview range)."""
        cfg = config if isinstance(config, dict) else load_sim_config(config)
        site = cfg["site"]
        origin = origin or Origin(float(site["lat"]), float(site["lon"]))
        epoch = epoch or parse_epoch(site["epoch"], key="site.epoch")
        w = cls(epoch=epoch, origin=origin, names=[name], config=cfg, seed=seed, vehicle=vehicle, ship=ship)
        w.place(name, north_m, east_m, depth_m, heading_deg, speed_mps)
        return w

    def place(self, name: str, north_m: float, east_m: float, depth_m: float, heading_deg: float,
              speed_mps: float = 0.0) -> None:
        i = self.names.index(name)
        self.fleet.place(i, north_m, east_m, depth_m, np.radians(heading_deg), speed_mps)
        self._arrays()
        self._X[-1] = self.fleet.x

    def lose(self, name: str, t: float | None = None) -> None:
        """From time t the vehicle is lost: no readings reach its agent, commands are ignored,
        its motor stops and it floats up; truth keeps recording where it goes."""
        self.lost_at[self.names.index(name)] = self.t if t is None else float(t)

    def drivers(self) -> dict[str, SimDriver]:
        return {name: SimDriver(self, i, name) for i, name in enumerate(self.names)}

    # ---- time ---------------------------------------------------------------------------
    def step(self, duration_s: float) -> None:
        """Advance the world by duration_s.

        Dynamics take whole fixed steps; the remainder carries over to the next call, so
        repeated step(0.25) with dt 0.1 advances 0.2, 0.3, 0.2, ... and stays on schedule.
        `world.t` is the time actually reached (readings are complete up to it).
        """
        self.t_target = max(getattr(self, "t_target", self.t), self.t) + float(duration_s)
        steps = int(np.floor((self.t_target - self.t) / self.dt + 1e-6))
        chunk = max(1, int(round(self.cfg["world"]["chunk_s"] / self.dt)))
        fleet, cur, dt = self.fleet, self.current, self.dt
        next_loss = self.lost_at[~self._stopped].min(initial=np.inf)
        for k in range(steps):
            if self.t >= next_loss:
                newly = (self.lost_at <= self.t) & ~self._stopped
                fleet.stop(newly)
                self._stopped |= newly
                next_loss = self.lost_at[~self._stopped].min(initial=np.inf)
            if self.t >= self._next_act:
                self._actuate()
            if cur.uniform:
                cn, ce = cur.at_fast(self.t, None, None)
            else:
                x = fleet.x
                cn, ce = cur.at(self.t, x[H_N], x[H_E])
            self.buf_x.append(fleet.step(cn, ce))
            self.t = round(self.t + dt, 9)
            self.buf_t.append(self.t)
            if (k + 1) % chunk == 0:
                self._process()
        self._process()

    def run_until(self, t: float) -> None:
        if t > self.t:
            self.t_target = self.t
            self.step(t - self.t)

    def position(self, name: str, t: float) -> np.ndarray:
        """True (north, east, depth) of a vehicle or of "ship" at time t (recent past or now)."""
        if name == "ship":
            if self.ship is None:
                raise KeyError(name)
            n, e, _ = self.ship.state(t)
            return np.array([n[0], e[0], 0.0])
        i = self.names.index(name)
        T, X = self._arrays()
        return np.array([_interp(t, T, X[:, r, i]) for r in (H_N, H_E, H_D)])

    def _reset_buffer(self, t: float) -> None:
        self.buf_t: list[float] = []          # steps not yet converted to arrays
        self.buf_x: list = []                 # one tuple of states per vehicle per step
        self._T = np.array([t], float)
        self._X = self.fleet.x[None].copy()   # (T, rows, N) recent states
        # _T and _X are views of [_lo, _lo + len(_T)) of these, grown in place: no copy of the
        # whole recent past (up to a minute of states) at every tick
        self._T_store, self._X_store, self._lo = self._T, self._X, 0

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Recent (times, states); new steps are converted once, here."""
        if self.buf_t:
            k = len(self.buf_t)
            new_x = np.asarray(self.buf_x, float).transpose(0, 2, 1)
            lo = self._lo
            hi = lo + len(self._T)
            if hi + k > len(self._T_store):
                # into fresh storage: views handed out before stay as they were
                m = hi - lo
                cap = max(2 * (m + k), 1024)
                T_store, X_store = np.empty(cap), np.empty((cap,) + self._X.shape[1:])
                T_store[:m], X_store[:m] = self._T, self._X
                self._T_store, self._X_store, self._lo = T_store, X_store, 0
                lo, hi = 0, m
            self._T_store[hi:hi + k] = self.buf_t
            self._X_store[hi:hi + k] = new_x
            self._T, self._X = self._T_store[lo:hi + k], self._X_store[lo:hi + k]
            self.buf_t, self.buf_x = [], []
        return self._T, self._X

    def truth(self, name: str) -> dict:
        """The vehicle's true state now (SI units, heading in degrees true)."""
        x = self.fleet.x[:, self.names.index(name)]
        return {"t": self.t, "north_m": x[H_N], "east_m": x[H_E], "depth_m": x[H_D],
                "roll_deg": np.degrees(x[H_ROLL]), "pitch_deg": np.degrees(x[H_PITCH]),
                "heading_deg": float(np.degrees(x[H_YAW]) % 360.0),
                "speed_mps": float(np.sqrt(x[H_VN] ** 2 + x[H_VE] ** 2 + x[H_VD] ** 2)), "surge_mps": x[H_U]}

    # ---- agents -------------------------------------------------------------------------
    def _command(self, i: int, a: Actuators, t: float | None = None) -> None:
        t = self.t if t is None else float(t)
        if self.lost_at[i] <= t:
            return
        due = round(t + self.latency_s, 9) - 1e-9
        self._held.append((due, i, a))
        self._next_act = min(self._next_act, due)

    def _actuate(self) -> None:
        """The held commands whose time has come, in the order given (a later one for the same
        vehicle overrides); none for a vehicle the world has stopped (lost)."""
        now, held = self.t, self._held
        due = [h for h in held if h[0] <= now]
        self._held = [h for h in held if h[0] > now]
        self._next_act = min((h[0] for h in self._held), default=np.inf)
        for _, i, a in due:
            if not self._stopped[i] and self.lost_at[i] > now:
                self.fleet.command(i, a.rpm, a.rudder_rad, a.elevator_rad)

    def _drain(self, i: int) -> list[SensorReading]:
        return readings_from(self._take(i))

    def _take(self, i: int) -> list[tuple[str, tuple, list]]:
        """What has reached vehicle i since the last call, as (stream, column names, columns
        as lists): plain data, cheap to hand to another process (see `readings_from`)."""
        if self.delayed[i]:
            due = [d for d in self.delayed[i] if d[0] <= self.t and d[0] < self.lost_at[i]]
            self.delayed[i] = [d for d in self.delayed[i] if d[0] > self.t]
            self.queues[i] += [(stream, cols) for _, stream, cols in due]
        out = []
        for item in self.queues[i]:
            if len(item) == 2:
                stream, cols = item
                out.append((stream, tuple(cols),
                            [v.tolist() if isinstance(v, np.ndarray) else list(v) for v in cols.values()]))
            else:      # a block of all vehicles (`_split`): this vehicle's column of each
                stream, ts, shaped, rows = item
                out.append((stream, ("t", *shaped), [ts[rows].tolist()] + [v[rows, i].tolist() for v in shaped.values()]))
        self.queues[i] = []
        return out

    def _emit(self, i: int, stream: str, cols: dict, *, log: bool = True) -> None:
        if len(cols["t"]) == 0:
            return
        if log:
            self.logs[i].setdefault(stream, []).append(cols)
        if stream in self.deliver:
            if self.lost_at[i] == np.inf:
                self.queues[i].append((stream, cols))
                return
            alive = np.asarray(cols["t"]) < self.lost_at[i]
            if alive.all():
                self.queues[i].append((stream, cols))
            elif alive.any():
                self.queues[i].append((stream, {k: np.asarray(v)[alive] for k, v in cols.items()}))

    # ---- sensors ------------------------------------------------------------------------
    def _times(self, rate_hz: float, t_a: float, t_b: float) -> np.ndarray:
        k0 = math.floor(t_a * rate_hz + 1e-9) + 1       # math.floor: these are scalars
        k1 = math.floor(t_b * rate_hz + 1e-9)
        if k1 < k0:
            return NO_TIMES      # half the ticks of a 4 Hz stream, three in four of a 1 Hz one
        return np.arange(k0, k1 + 1, dtype=float) / rate_hz

    def _interp(self, T: np.ndarray, X: np.ndarray, ts: np.ndarray, rows=None) -> np.ndarray:
        """(len(ts), rows, N) states at times ts, linear between dynamics steps (only `rows` filled)."""
        j = np.minimum(np.maximum(T.searchsorted(ts), 1), len(T) - 1)
        j0 = j - 1
        w = ((ts - T[j0]) / (T[j] - T[j0]))[:, None, None]
        if rows is None:
            return X[j0] * (1.0 - w) + X[j] * w
        S = np.zeros((len(ts),) + X.shape[1:])
        rows = tuple(rows)
        r = ROW_INDEX.get(rows)
        if r is None:
            r = ROW_INDEX[rows] = np.array(rows, int)[None, :]
        # only the bracketing steps' rows gathered (one fancy index each), not the whole buffer's
        S[:, r[0], :] = X[j0[:, None], r] * (1.0 - w) + X[j[:, None], r] * w
        return S

    def _field_ned(self, ts: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Earth field, total local field), both (M,3) flattened over (time, vehicle)."""
        n = S.shape[2]
        earth = self.earth.at(ts).repeat(n, axis=0)
        pts = S[:, H_N:H_D + 1, :].transpose(0, 2, 1).reshape(-1, 3)     # (time, vehicle) rows of n, e, d
        total = earth.copy()
        if self.ship is not None:
            sn, se, sh = self.ship.state(ts)
            sne = np.empty((len(ts), 2))
            sne[:, 0], sne[:, 1] = sn, se
            sne = sne.repeat(n, axis=0)
            near = np.hypot(pts[:, 0] - sne[:, 0], pts[:, 1] - sne[:, 1]) < SHIP_REACH_M
            if near.any():
                total[near] += self.ship_magnet.field_nt(pts[near], sne[near], sh.repeat(n)[near], earth[near])
        for p in self.pilings:
            total += p.field_nt(pts, earth)
        return earth, total

    SENSOR_STREAMS = ("compass", "attitude", "depth", "speed", "imu", "mag", "gps", "truth_full")

    def _process(self, force: bool = False) -> None:
        """Sample sensors up to now: streams an agent receives at once, the rest (log only:
        the 50 Hz magnetometer, truth) in blocks of chunk_s, or all when `force`."""
        t_b = self.t
        T, X = self._arrays()
        chunk = self.cfg["world"]["chunk_s"]
        cache: dict = {}
        done = self.t_done_s
        for stream, delivered, rate, rows, sample in self._stream_table():
            t_a = done[stream]
            if t_b <= t_a or not (force or delivered or t_b - t_a >= chunk - 1e-9):
                continue
            key = (rate, t_a, rows)
            if key not in cache:
                ts = self._times(rate, t_a, t_b)
                cache[key] = (ts, self._interp(T, X, ts, rows) if len(ts) else None)
            ts, S = cache[key]
            if len(ts):
                sample(ts, S, t_a, t_b)
            done[stream] = t_b
        if t_b > self.t_done:
            self._ranging(T, X, self.t_done, t_b)
            self._ship_reports(self.t_done, t_b)
            self.t_done = t_b
        oldest = min(self.t_done_s.values())
        keep = int(T.searchsorted(min(oldest, t_b - KEEP_S) - 1e-9)) - 1
        if keep > 0:
            self._T, self._X = self._T[keep:], self._X[keep:]
            self._lo += keep

    def _stream_table(self) -> list[tuple]:
        """Per sensor stream, in `SENSOR_STREAMS` order: (name, delivered to agents, rate (Hz),
        the history rows it needs (None: all), its sampler). Read from the config once, at the
        first tick, not every tick (the config is fixed when the world is made)."""
        table = self.__dict__.get("_streams")
        if table is None:
            table = self._streams = []
            for stream in self.SENSOR_STREAMS:
                rate = self.cfg["world"]["truth_rate_hz"] if stream == "truth_full" else \
                    self.cfg["magnetometer" if stream == "mag" else stream]["rate_hz"]
                rows = MAG_ROWS if stream == "mag" else IMU_ROWS if stream == "imu" else None
                table.append((stream, stream in self.deliver, rate, rows, getattr(self, "_s_" + stream)))
        return table

    def flush(self) -> None:
        """Sample every stream up to now (done before any log is read or written)."""
        self._process(force=True)

    def _split(self, stream: str, ts: np.ndarray, cols: dict) -> None:
        """Columns laid out (time, vehicle) flattened: logged once as (time, vehicle) blocks,
        and queued for each vehicle as a reference into the block (its column is taken out
        when it reads, `_take`), not copied out per vehicle at every tick."""
        if len(ts) == 0:
            return
        n = len(self.names)
        shaped = {k: np.asarray(v).reshape(len(ts), n) for k, v in cols.items()}
        self.block_logs.setdefault(stream, []).append((ts, shaped))
        if stream not in self.deliver:
            return
        every = slice(None)
        for i in range(n):
            lost = self.lost_at[i]
            if lost == math.inf:
                self.queues[i].append((stream, ts, shaped, every))
                continue
            alive = ts < lost
            if alive.all():
                self.queues[i].append((stream, ts, shaped, every))
            elif alive.any():
                self.queues[i].append((stream, ts, shaped, np.nonzero(alive)[0]))

    @staticmethod
    def _flat(S, r):
        return S[:, r, :].reshape(-1)

    def _vi(self, ts):
        """Vehicle index of each (time, vehicle) row; one array per block length, shared
        (read only): np.tile costs more than the sensors it indexes for a tick's few samples."""
        m = len(ts)
        vi = self._vi_cache.get(m)
        if vi is None:
            vi = self._vi_cache[m] = np.tile(np.arange(len(self.names)), m)
            vi.flags.writeable = False
        return vi

    def _s_compass(self, ts, S, t_a, t_b):
        _, b_local = self._field_ned(ts, S)
        h = sensors.compass_deg(self._flat(S, H_YAW), b_local, self._vi(ts), self.errors,
                                self.cfg["compass"]["noise_deg"], self.rngs["compass"])
        self._split("compass", ts, {"heading_deg": h})

    def _specific_force(self, S, roll=None, pitch=None):
        return self._specific_force_trig(S, roll, pitch)[:2]

    def _specific_force_trig(self, S, roll=None, pitch=None):
        """(R body -> NED, specific force in the body, (sin, cos) of roll and pitch)."""
        f = self._flat
        if roll is None:
            roll, pitch = f(S, H_ROLL), f(S, H_PITCH)
        R, trig = rot_body_to_ned_trig(roll, pitch, f(S, H_YAW))
        acc = S[:, H_AN:H_AD + 1, :].transpose(0, 2, 1).reshape(-1, 3)    # column_stack of the three
        return R, sensors.specific_force(acc, R), trig

    def _s_attitude(self, ts, S, t_a, t_b):
        _, fb = self._specific_force(S)
        roll, pitch = sensors.attitude_deg(fb, self._vi(ts), self.errors, self.cfg["attitude"]["noise_deg"],
                                           self.rngs["attitude"])
        self._split("attitude", ts, {"roll_deg": roll, "pitch_deg": pitch})

    def _s_depth(self, ts, S, t_a, t_b):
        d = sensors.depth_m(self._flat(S, H_D), self._vi(ts), self.errors, self.cfg["depth"]["noise_m"],
                            self.rngs["depth"])
        self._split("depth", ts, {"depth_m": d})

    def _s_speed(self, ts, S, t_a, t_b):
        sp = sensors.speed_mps(self._flat(S, H_RPM), self._vi(ts), self.errors, self.auv.speed_per_rpm,
                               self.cfg["speed"]["noise_mps"], self.rngs["speed"])
        self._split("speed", ts, {"speed_mps": sp})

    def _s_imu(self, ts, S, t_a, t_b):
        f = self._flat
        roll, pitch = f(S, H_ROLL), f(S, H_PITCH)      # flattened once for both
        R, fb, trig = self._specific_force_trig(S, roll, pitch)
        rates = np.empty((len(ts) * len(self.names), 3))
        rates[:, 0], rates[:, 1], rates[:, 2] = body_rates_trig(trig, f(S, H_DROLL), f(S, H_DPITCH), f(S, H_DYAW))
        a, w = sensors.imu(fb, rates, R, self.lat_rad, self._vi(ts), self.errors, self.cfg["imu"], self.rngs["imu"])
        self._split("imu", ts, {"ax": a[:, 0], "ay": a[:, 1], "az": a[:, 2],
                                "wx": w[:, 0], "wy": w[:, 1], "wz": w[:, 2]})

    def _s_gps(self, ts, S, t_a, t_b):
        cfg, n = self.cfg["gps"], len(self.names)
        surf = self._flat(S, H_D) < cfg["max_depth_m"]
        if not surf.any():
            return
        g = self.rngs["gps"]
        k = int(surf.sum())
        nn = self._flat(S, H_N)[surf] + cfg["noise_m"] * g.standard_normal(k)
        ee = self._flat(S, H_E)[surf] + cfg["noise_m"] * g.standard_normal(k)
        lat, lon = ned_to_geodetic(nn, ee, self.origin)
        tt, vi = ts.repeat(n)[surf], self._vi(ts)[surf]
        for i in range(n):
            sel = vi == i
            if sel.any():
                self._emit(i, "gps", {"t": tt[sel], "lat": np.atleast_1d(lat)[sel], "lon": np.atleast_1d(lon)[sel]})

    def _s_truth_full(self, ts, S, t_a, t_b):
        f = self._flat
        vn, ve, vd = f(S, H_VN), f(S, H_VE), f(S, H_VD)
        self._split("truth_full", ts, {
            "north_m": f(S, H_N), "east_m": f(S, H_E), "depth_m": f(S, H_D),
            "roll_deg": np.degrees(f(S, H_ROLL)), "pitch_deg": np.degrees(f(S, H_PITCH)),
            "heading_deg": np.mod(np.degrees(f(S, H_YAW)), 360.0),
            "speed_mps": np.sqrt(vn * vn + ve * ve + vd * vd), "surge_mps": f(S, H_U),
            "vn_mps": vn, "ve_mps": ve, "vd_mps": vd, "current_n_mps": f(S, H_CN),
            "current_e_mps": f(S, H_CE), "yaw_rate_dps": np.degrees(f(S, H_DYAW)), "rpm": f(S, H_RPM)})

    def _s_mag(self, ts, S, t_a, t_b) -> None:
        cfg = self.cfg["magnetometer"]
        n = len(self.names)
        f = self._flat
        vi = self._vi(ts)
        _, b_ned = self._field_ned(ts, S)
        b_body = ned_to_body(f(S, H_ROLL), f(S, H_PITCH), f(S, H_YAW), b_ned).reshape(len(ts), n, 3)
        rpm = f(S, H_RPM)
        out = np.empty_like(b_body)
        for i in range(n):
            out[:, i, :] = self.magnets[i].apply(b_body[:, i, :], rpm.reshape(len(ts), n)[:, i])
        out = out.reshape(-1, 3)
        rng = self.rngs["mag"]
        # slow electrical and vibration noise: first-order Gauss-Markov per axis, continuous over blocks
        a = np.exp(-1.0 / (cfg["rate_hz"] * cfg["flicker_tau_s"]))
        e = self.rngs["mag-flicker"].standard_normal((len(ts), n * 3)) * cfg["flicker_nt"] * np.sqrt(1 - a * a)
        fl, self.flicker_state = first_order_filter(e, a, self.flicker_state)
        out += fl.reshape(-1, 3)
        # motor ripple at the shaft frequency, seen through the DAQ's boxcar average
        f_shaft = np.abs(rpm) / 60.0
        atten = np.sinc(f_shaft / cfg["rate_hz"])
        ripple = self._ripple[vi] * atten * np.sin(2 * np.pi * f_shaft * ts.repeat(n))
        out += ripple[:, None] * np.array([0.6, 0.3, 0.74])
        n_avg = max(1, int(round(cfg["adc_rate_hz"] / cfg["rate_hz"])))
        out = fluxgate_decimate(out, rng, n_avg=n_avg, noise_nt=cfg["noise_nt"], lsb_nt=cfg["lsb_nt"],
                                range_nt=cfg["range_nt"]).reshape(len(ts), n, 3)
        self._add_random_gaps(t_a, t_b)
        ok = np.ones(len(ts), bool)
        for g0, g1 in self.gaps:
            if g1 > t_a and g0 <= t_b:
                ok &= ~((ts >= g0) & (ts < g1))
        for i in range(n):
            # float32 keeps 0.004 nT at 100,000 nT, finer than the decimated LSB (0.012 nT); half the memory
            o = out[ok, i, :].astype(np.float32)
            self._emit(i, "mag", {"t": ts[ok], "bx_nT": o[:, 0], "by_nT": o[:, 1], "bz_nT": o[:, 2]})

    def _add_random_gaps(self, t_a, t_b) -> None:
        rate = self.cfg["magnetometer"]["gap_rate_per_h"]
        if rate <= 0:
            return
        g = self.rngs["gaps"]
        k = g.poisson(rate * (t_b - t_a) / 3600.0)
        starts = g.uniform(t_a, t_b, k)
        new = [(s, s + self.cfg["magnetometer"]["gap_length_s"]) for s in starts]
        self.gaps += new       # a gap may run on into the next block

    def _ranging(self, T, X, t_a, t_b) -> None:
        cfg = self.cfg["ranging"]
        if cfg["mode"] == "off" or not self.beacons:
            return
        nb = len(self.beacons)
        interval = cfg["interval_s"]
        one_way = cfg["mode"] == "one_way"
        pings = self._pings(t_a, t_b, interval, one_way)      # (t0, vehicle), each to every transponder
        if not pings and not (len(self.pending) and (self.pending[:, 3] <= t_b).any()):
            return                          # nothing sent, nothing due
        # (T, rows * N) states: vehicle v's north, east, depth at step j are Xf[j, v + N * (0, 1, 2)]
        # (H_N, H_E, H_D are rows 0-2), gathered in one index of a 2-d view
        Xf = X.reshape(len(X), -1)
        n_v = len(self.names)

        T_first, T_last, j_max = T[0], T[-1], len(T) - 1
        span = T[1:] - T[:-1]         # T[j] - T[j0] of every step, subtracted once per call, not per solve

        ned = NED_COLS * n_v

        def vehicles_at(t, vi, cols=None):
            """(M, 3) positions of vehicles vi at times t (`cols`: their columns in Xf, if known)."""
            tc = _clip(t, T_first, T_last)       # held beyond the last step
            j0 = _clip(T.searchsorted(tc), 1, j_max) - 1
            w = ((tc - T[j0]) / span[j0])[:, None]
            if cols is None:
                cols = vi[:, None] + ned
            j0 = j0[:, None]
            return Xf[j0, cols] * (1 - w) + Xf[j0 + 1, cols] * w

        def beacons_at(t, bi):
            return self._beacon_placer(bi)(t)

        # rows: t0, vehicle, beacon, when the reply may have arrived (solve no earlier), and
        # what the ping fixes already (`_depart`)
        legs = 1.0 if one_way else 2.0
        blocks = [self.pending] if len(self.pending) else []
        plain, c_w = self._plain_ship, self.c_water
        for t0, i in pings:
            if plain:
                # in floats: the same numbers as the numpy rows below, without two dozen
                # numpy calls on seven-element rows (None: a pair never solved yet)
                est = self._first_look_floats(t0, i, legs)
                if est is not None:
                    blocks.append(self._ping_rows(t0, i, est, self._depart_floats(t0, i, T, X, cfg["turnaround_s"],
                                                                                 one_way)))
                    continue
            new = np.empty((nb, PEND_COLS))
            new[:, 0], new[:, 1], new[:, 2] = t0, i, self._beacon_index
            # the pair's last solved path, moved on at most CLOSING_MPS since: an early
            # enough guess (a reply found not yet in is solved again when its time comes),
            # without placing vehicle and transponder anew for every ping
            d0 = np.maximum(self._last_path[i] - CLOSING_MPS * (t0 - self._last_path_t[i]), 0.0)
            fresh = ~np.isfinite(d0)
            if fresh.any():
                f = fresh.nonzero()[0]
                d0[f] = np.linalg.norm(vehicles_at(new[f, 0], np.full(len(f), i)) - beacons_at(new[f, 0], f),
                                       axis=1)
            new[:, 3] = t0 + legs * d0 / c_w - 0.05
            if plain:
                new[:, P_P0.start:] = self._depart_floats(t0, i, T, X, cfg["turnaround_s"], one_way)
            else:
                self._depart(new, vehicles_at(new[:1, 0], new[:1, 1].astype(int)), cfg["turnaround_s"], one_way)
            blocks.append(new)
        pend = blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
        pend = pend[pend[:, 0] >= T[0]]     # older than the buffer: cannot be solved (should not happen)
        sel = (pend[:, 3] <= t_b).nonzero()[0]
        if not len(sel):
            self.pending = pend
            return
        rows = pend[sel]
        t0, p0, t2, b2 = rows[:, 0], rows[:, P_P0], rows[:, P_T2], rows[:, P_B2]
        vi = rows[:, 1].astype(int)
        bi = rows[:, 2].astype(int)

        cols = vi[:, None] + ned

        def vehicle_at(t):
            return vehicles_at(t, vi, cols)

        # `acoustics.solve_replies`, its first half done when the ping was sent (`_depart`)
        t3 = acoustics.reply_arrival(t2, b2, rows[:, P_T3], vehicle_at, self.c_water)
        path = acoustics.reply_path(t0, t2, t3, self.c_water, cfg["turnaround_s"], one_way)
        self._last_path[vi, bi] = path
        self._last_path_t[vi, bi] = t0
        ready = t3 <= t_b
        r = ready.nonzero()[0]
        if len(r) < len(sel):
            late = ~ready
            pend[sel[late], 3] = t3[late] - 0.02            # estimate from the last known position
        # late replies (still in flight) wait for the next block; stale ones are dropped
        stay = pend[:, 0] > t_b - KEEP_S / 2
        stay[sel[r]] = False
        self.pending = pend[stay]
        if not len(r):
            return
        dz = np.abs(b2[r, 2] - p0[r, 2])
        t0, vi, bi, t2, t3, path = t0[r], vi[r], bi[r], t2[r], t3[r], path[r]
        sin_el = dz / np.maximum(path, 1e-3)
        travel = (t3 - t2) if one_way else 0.5 * (t3 - t0 - cfg["turnaround_s"])
        keep, meas, outl = acoustics.corrupt(path, travel, sin_el, cfg, self.c_assumed, t3, one_way,
                                             self.rngs["ranges"])
        ids = self._beacon_ids
        for i in sorted(set(vi[keep].tolist())):      # the vehicles with replies in (one or two)
            k = (keep & (vi == i)).nonzero()[0]
            k = k[t3[k].argsort(kind="stable")]        # in order of arrival
            tt = t3[k]
            beacon = ids[bi[k]]
            self._emit(i, "ranges", {"t": tt, "beacon": beacon, "range_m": meas[k], "t_ping": t0[k]})
            self.logs[i].setdefault("ranges_truth", []).append(
                {"t": tt, "beacon": beacon, "true_range_m": path[k], "outlier": outl[k].astype(int)})

    def _depart(self, new: np.ndarray, p0: np.ndarray, turnaround_s: float, one_way: bool) -> None:
        """Fill a ping's rows (one per transponder, `new`) with what the ping fixes: the vehicle
        at t0 (p0, (1, 3)), when the reply leaves the transponder, where that is, and the first
        guess of its arrival (`acoustics.reply_departure`). None of it depends on the vehicle's
        track after t0, so it is worked out once, not again at every tick the reply is looked
        for; it is the same number for number (element by element, the same operations)."""
        placer = self._placer_all
        if placer is None:
            placer = self._placer_all = self._beacon_placer(np.arange(len(self.beacons)))
        new[:, P_P0] = p0
        t2, b2, t3 = acoustics.reply_departure(new[:, 0], new[:, P_P0], placer, self.c_water, turnaround_s,
                                               one_way)
        new[:, P_T2], new[:, P_B2], new[:, P_T3] = t2, b2, t3

    @staticmethod
    def _ping_rows(t0: float, i: int, est: list[float], dep: list[tuple]) -> np.ndarray:
        """A ping's rows of `pending` (PEND_COLS values each) from its floats, in one conversion."""
        flat = []
        for j, (e, d) in enumerate(zip(est, dep)):
            flat += (t0, i, j, e)
            flat += d
        return np.array(flat).reshape(len(est), PEND_COLS)

    def _first_look_floats(self, t0: float, i: int, legs: float) -> list[float] | None:
        """When to look first for the replies to vehicle i's ping at t0 (`_ranging`'s
        estimate from the last solved paths, in floats), or None if a pair has no path yet."""
        c_w, isfinite = self.c_water, math.isfinite
        est = []
        for p, pt in zip(self._last_path[i].tolist(), self._last_path_t[i].tolist()):
            d0 = max(p - CLOSING_MPS * (t0 - pt), 0.0)     # NaN stays NaN, as np.maximum keeps it
            if not isfinite(d0):
                return None
            est.append(t0 + legs * d0 / c_w - 0.05)
        return est

    def _depart_floats(self, t0: float, i: int, T: np.ndarray, X: np.ndarray,
                       turnaround_s: float, one_way: bool) -> list[tuple]:
        """`_depart` in plain floats, for a world whose ship (if any) `has_plain_states`: a
        ping's few rows cost more in numpy calls than in arithmetic. The same IEEE operations
        in the same order as `vehicles_at`, `_beacon_placer` and `acoustics.reply_departure`
        (a distance is sqrt((dx*dx + dy*dy) + dz*dz), as np.add.reduce sums three)."""
        sqrt, cos, sin, c_w = math.sqrt, math.cos, math.sin, self.c_water
        # the vehicle at t0, as `vehicles_at` interpolates it
        T_first, T_last, j_max = T.item(0), T.item(-1), len(T) - 1
        tc = T_first if t0 < T_first else (T_last if t0 > T_last else t0)
        j0 = min(max(int(T.searchsorted(tc)), 1), j_max) - 1
        ta, tb = T.item(j0), T.item(j0 + 1)
        w = (tc - ta) / (tb - ta)
        u = 1 - w
        pn, pe, pd = (X.item(j0, r, i) * u + X.item(j0 + 1, r, i) * w for r in (H_N, H_E, H_D))
        fixed, ship, levers = self._depart_rows
        states_of = self.ship.states_of if ship else None

        def placed(ts):
            """The ship's transponders (rows `ship`) at times ts, as `_beacon_placer` places them."""
            out = []
            for n, e, h, (lx, ly, lz) in zip(*states_of(ts), levers):
                c, s_ = cos(h), sin(h)
                out.append((n + c * lx - s_ * ly, e + s_ * lx + c * ly, lz))
            return out

        nb = len(self.beacons)
        b = [None] * nb
        for j, pos in fixed:
            b[j] = pos
        if ship:
            # every transponder at t0: the ship's state once (a batch of equal times is its element)
            first = states_of([t0])
        if one_way:
            t2 = [t0] * nb
        else:
            if ship:
                for j, q in zip(ship, _placed_once(first, levers, cos, sin)):
                    b[j] = q
            t1 = []
            for bn, be, bd in b:
                dn, de, dd = bn - pn, be - pe, bd - pd
                t1.append(t0 + sqrt(dn * dn + de * de + dd * dd) / c_w)
            if ship:
                for j, (bn, be, bd) in zip(ship, placed([t1[j] for j in ship])):     # fixed ones: t1 as before
                    b[j] = (bn, be, bd)
                    dn, de, dd = bn - pn, be - pe, bd - pd
                    t1[j] = t0 + sqrt(dn * dn + de * de + dd * dd) / c_w
            t2 = [t + turnaround_s for t in t1]
        if ship:
            at_t2 = _placed_once(first, levers, cos, sin) if one_way else placed([t2[j] for j in ship])
            for j, q in zip(ship, at_t2):
                b[j] = q
        out = []
        for t, (bn, be, bd) in zip(t2, b):
            dn, de, dd = bn - pn, be - pe, bd - pd
            out.append((pn, pe, pd, t, bn, be, bd, t + sqrt(dn * dn + de * de + dd * dd) / c_w))
        return out        # per row: p0, t2, b2, t3 side by side (`PEND_COLS` from P_P0 on)

    @property
    def _plain_ship(self) -> bool:
        return self.ship is None or self.ship.has_plain_states

    @property
    def _depart_rows(self):
        """(fixed transponders as (row, (n, e, d)), the ship's rows, their levers (x, y, z))."""
        rows = self.__dict__.get("_depart_rows_")
        if rows is None:
            fixed = [(j, tuple(self._beacon_pos[j].tolist())) for j in range(len(self.beacons))
                     if self._beacon_fixed[j]]
            ship = [j for j in range(len(self.beacons)) if not self._beacon_fixed[j]]
            rows = self._depart_rows_ = (fixed, ship, [tuple(self._beacon_lever[j].tolist()) for j in ship])
        return rows

    def _pings(self, t_a: float, t_b: float, interval: float, one_way: bool) -> list[tuple[float, int]]:
        """(t0, vehicle) of the interrogations in (t_a, t_b], by vehicle, then time; called with
        t_a the previous call's t_b."""
        n = len(self.names)
        pings = []
        # a vehicle whose next ping (found the last time it was looked at, as t_a only grows)
        # is still more than 1e-6 of an interval away cannot ping yet (the floor's 1e-9 slack
        # is far inside that): most ticks, six of the seven are passed over without a floor
        next_ping, margin = self._next_ping, 1e-6 * interval
        for i in range(n):
            if t_b < next_ping[i] - margin:
                continue
            phase = 0.0 if one_way else i * interval / n      # vehicles take turns interrogating
            k0 = math.floor((t_a - phase) / interval + 1e-9) + 1
            k1 = math.floor((t_b - phase) / interval + 1e-9)
            for k in range(k0, k1 + 1):
                pings.append((k * interval + phase, i))
            next_ping[i] = (k1 + 1) * interval + phase
        return pings

    def _beacon_placer(self, bi: np.ndarray):
        """positions_at(t) -> (M, 3) of the transponders `bi` at times t (M,): the fixed ones
        looked up once, the ship's from its true pose; the last answer is kept, as the
        solver asks again for the same times."""
        pos = self._beacon_pos[bi]
        ship = (~self._beacon_fixed[bi]).nonzero()[0]
        if not len(ship):
            return lambda t: pos
        lever = self._beacon_lever[bi[ship]]
        lx, ly, lz = lever[:, 0], lever[:, 1], lever[:, 2]
        pos[ship, 2] = lz                   # (pos is a copy) the lever's depth does not move
        memo: list = [None, None]

        def at(t):
            if memo[0] is t:
                return memo[1]
            out = pos.copy()
            sn, se, sh = self.ship.state(t[ship])
            c, s_ = np.cos(sh), np.sin(sh)
            out[ship, 0] = sn + c * lx - s_ * ly
            out[ship, 1] = se + s_ * lx + c * ly
            memo[0], memo[1] = t, out
            return out

        return at

    def _ship_reports(self, t_a, t_b) -> None:
        """The ship's GPS/gyro report (ship.csv) and its broadcast to vehicles over the link."""
        n = len(self.names)
        if not self.beacons_sent:
            fixed = [b for b in self.beacons if b.ship_index is None]
            if fixed:
                cols = {"beacon": np.array([b.id for b in fixed], dtype=object), "t": np.zeros(len(fixed)),
                        "north_m": np.array([b.north_m for b in fixed]),
                        "east_m": np.array([b.east_m for b in fixed]),
                        "depth_m": np.array([b.depth_m for b in fixed])}
                for i in range(n):
                    self._emit(i, "beacons", dict(cols), log=False)
            self.beacons_sent = True
        if self.ship is None:
            return
        sc = self.cfg["ship"]
        ts = self._times(sc["report_rate_hz"], t_a, t_b)
        if not len(ts):
            return
        g = self.rngs["ship"]
        sn, se, sh = self.ship.state(ts)
        rep = {"t": ts, "north_m": sn + sc["gps_noise_m"] * g.standard_normal(len(ts)),
               "east_m": se + sc["gps_noise_m"] * g.standard_normal(len(ts)),
               "heading_deg": np.mod(np.degrees(sh) + sc["heading_noise_deg"] * g.standard_normal(len(ts)), 360.0)}
        speed = self.ship.speed_mps(ts)
        rep["speed_mps"] = np.maximum(speed + 0.05 * g.standard_normal(len(ts)), 0.0)
        true = {"t": ts, "north_m": sn, "east_m": se, "heading_deg": np.mod(np.degrees(sh), 360.0),
                "speed_mps": speed}
        self.ship_log.append((rep, true))
        # broadcast: every `broadcast_s` the ship sends its latest report down the acoustic link
        every = float(sc["broadcast_s"])
        ship_beacons = [b for b in self.beacons if b.ship_index is not None and "beacons" in self.deliver]
        sends = np.nonzero(np.floor(ts / every + 1e-9) * every >= ts - 1e-9)[0]
        if not len(sends):
            return
        T, X = self._arrays()
        at = self._interp(T, X, ts[sends], (H_N, H_E, H_D))
        for m, k in enumerate(sends):
            row = {c: float(v[k]) for c, v in rep.items()}
            where = [transponder_from_report(row, self.ship.transponders[b.ship_index]) for b in ship_beacons]
            p_ship = (sn[k], se[k], 0.0)
            for i, name in enumerate(self.names):
                when = self.link.deliver(24, "ship", name, float(ts[k]), p_ship, at[m, H_N:H_D + 1, i])
                if when is None:
                    continue
                if when >= self.lost_at[i]:
                    continue
                # the report reaches the agent when the link delivers it, not when it was made
                ship_row = {"t": [float(ts[k])], "north_m": [row["north_m"]], "east_m": [row["east_m"]],
                            "heading_deg": [row["heading_deg"]], "speed_mps": [row["speed_mps"]],
                            "t_received": [when]}
                if "ship" in self.deliver:
                    self.delayed[i].append((when, "ship", ship_row))
                for b, pos in zip(ship_beacons, where):
                    self.delayed[i].append((when, "beacons", {"beacon": [b.id], "t": [float(ts[k])],
                                                              "north_m": [pos[0]], "east_m": [pos[1]],
                                                              "depth_m": [pos[2]], "t_received": [when]}))

    # ---- output -------------------------------------------------------------------------
    def stream(self, name: str, stream: str) -> dict[str, np.ndarray]:
        """A logged stream of one vehicle so far, columns concatenated ("truth" for truth)."""
        self.flush()
        key = "truth_full" if stream == "truth" else stream
        i = self.names.index(name)
        if self.block_logs.get(key):
            ts, shaped = self._joined_blocks(key)
            return {"t": ts.copy(), **{k: v[:, i].copy() for k, v in shaped.items()}}
        parts = self.logs[i].get(key, [])
        if not parts:
            return {}
        return {c: np.concatenate([np.asarray(p[c]) for p in parts]) for c in parts[0]}

    def _joined_blocks(self, key: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """A block stream's log as one (time, vehicle) block: joined once, then every vehicle's
        columns are slices of it (not a dict per block and vehicle, joined per vehicle)."""
        blocks = self.block_logs[key]
        if len(blocks) > 1:
            joined = (np.concatenate([ts for ts, _ in blocks]),
                      {k: np.concatenate([shaped[k] for _, shaped in blocks]) for k in blocks[0][1]})
            blocks[:] = [joined]      # later blocks are appended after it
        return blocks[0]

    def ship_table(self, *, true: bool = False) -> dict[str, np.ndarray]:
        self.flush()
        if not self.ship_log:
            return {}
        if len(self.ship_log) > 1:
            # joined once (beacon_table asks again for every vehicle's log); reports come after it
            self.ship_log[:] = [tuple({c: np.concatenate([np.asarray(p[k][c]) for p in self.ship_log])
                                       for c in self.ship_log[0][k]} for k in (0, 1))]
        return {c: np.array(v) for c, v in self.ship_log[0][1 if true else 0].items()}

    def beacon_table(self) -> dict[str, np.ndarray]:
        """beacons.csv: fixed transponders one row each; ship transponders along the *reported* track."""
        ids, ts, ns, es, ds = [], [], [], [], []
        rep = self.ship_table()
        for b in self.beacons:
            if b.ship_index is None:
                ids.append([b.id]); ts.append([0.0]); ns.append([b.north_m]); es.append([b.east_m]); ds.append([b.depth_m])
            elif rep:
                tp = self.ship.transponders[b.ship_index]
                pos = transponder_from_report(rep, tp)
                ids.append([b.id] * len(rep["t"])); ts.append(rep["t"]); ns.append(pos[0]); es.append(pos[1]); ds.append(pos[2])
        if not ids:
            return {}
        return {"beacon": np.array(sum((list(i) for i in ids), []), dtype=object), "t": np.concatenate(ts),
                "north_m": np.concatenate(ns), "east_m": np.concatenate(es), "depth_m": np.concatenate(ds)}

    def vehicle_log(self, name: str) -> VehicleLog:
        streams = {}
        for s in ("compass", "attitude", "depth", "speed", "imu", "ranges", "mag", "gps", "truth"):
            tab = self.stream(name, s)
            if tab:
                streams[s] = tab
        beacons = self.beacon_table()
        if beacons:
            streams["beacons"] = beacons
        rt = self.stream(name, "ranges_truth")
        if rt:
            streams["ranges_truth"] = rt
        meta = {"source": "sim_stub", "seed": self.seed, "vehicle_model": self.vehicle_params["vehicle"]["name"],
                "ranging_mode": self.cfg["ranging"]["mode"], "ranges_t": "reception time; t_ping is the interrogation"}
        return VehicleLog(vehicle=name, epoch=self.epoch, origin=self.origin, streams=streams,
                          sound_speed_mps=self.c_assumed, declination_deg=round(self.declination_deg, 3),
                          meta_extra=meta)

    def write_run(self, run_dir: str | Path) -> None:
        """ship.csv (as recorded) + ship_truth.csv + vehicles/<name>/ (with truth.csv).

        Writes into run_dir as it is: a caller that must not leave half a run behind passes
        the staging directory of `fleetplan.outdir.staged_output`.
        """
        self.flush()
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        if self.ship_log:
            write_csv(run_dir / "ship.csv", self.ship_table())
            write_csv(run_dir / "ship_truth.csv", self.ship_table(true=True))
        for name in self.names:
            write_vlog(run_dir / "vehicles" / name, self.vehicle_log(name))


def _placed_once(state, levers, cos, sin) -> list[tuple[float, float, float]]:
    """The ship's transponders for one ship state ([n], [e], [h]): each at its lever arm."""
    (n,), (e,), (h,) = state
    c, s_ = cos(h), sin(h)
    return [(n + c * lx - s_ * ly, e + s_ * lx + c * ly, lz) for lx, ly, lz in levers]


def first_order_filter(e: np.ndarray, a: float, z: np.ndarray, block: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """y[k] = a y[k-1] + e[k] down axis 0, with the state z = a y[-1] carried in and out: what
    `scipy.signal.lfilter([1], [1, -a], e, axis=0, zi=z)` returns, without importing
    scipy.signal (0.7 s of a dry run's start-up). Blocks of `block` rows: within one,
    y = T e + a^k z with T[k, j] = a^(k-j) lower triangular (a^block stays far from underflow)."""
    e = np.asarray(e, float)
    z = np.asarray(z, float).reshape(1, -1)
    m = len(e)
    if m == 0:
        return e.copy(), z.copy()
    L = min(block, m)
    k = np.arange(L)
    T = np.tril(a ** np.maximum(k[:, None] - k[None, :], 0))
    pw = (a ** k)[:, None]
    y = np.empty_like(e)
    for s in range(0, m, L):
        eb = e[s:s + L]
        lb = len(eb)
        yb = T[:lb, :lb] @ eb + pw[:lb] * z
        y[s:s + lb] = yb
        z = a * yb[-1:]
    return y, z


def plan_beacons(plan) -> list[Beacon]:
    """The fixed bottom transponders of a plan's `range` table ({id, north, east, depth_m} in
    the plan's frame, or {id, lat, lon, depth_m})."""
    from fleetplan.geodesy import geodetic_to_ned

    rng = (getattr(plan, "extra", None) or {}).get("range") or {}
    out = []
    for k, tp in enumerate(rng.get("transponders", []) if isinstance(rng, dict) else []):
        try:
            if "north" in tp and "east" in tp:
                n, e = float(tp["north"]), float(tp["east"])
            else:
                n, e, _ = geodetic_to_ned(float(tp["lat"]), float(tp["lon"]), plan.origin)
                n, e = float(n), float(e)
            out.append(Beacon(str(tp["id"]), n, e, float(tp.get("depth_m", tp.get("depth", 0.0)))))
        except (KeyError, TypeError, ValueError):
            raise UserError("needs id and north, east (or lat, lon) and depth_m",
                            key=f"range.transponders[{k}]") from None
    return out


def transponder_from_report(rep: dict, tp: dict) -> np.ndarray:
    """(3, ...) NED of a ship transponder from a reported ship pose (reference point, heading)."""
    h = np.radians(np.asarray(rep["heading_deg"], float))
    x, y, z = float(tp["x"]), float(tp["y"]), float(tp.get("z", 2.0))
    n = np.asarray(rep["north_m"], float) + np.cos(h) * x - np.sin(h) * y
    e = np.asarray(rep["east_m"], float) + np.sin(h) * x + np.cos(h) * y
    return np.array([n, e, np.full_like(n, z)])
