"""A pymavlink connection to one vehicle: open it, find the vehicle by its HEARTBEAT, talk to it.

Connection strings are pymavlink's (`udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcp:HOST:PORT`,
`tcpin:…`, a serial device `/dev/ttyUSB0` or `/dev/ttyUSB0,57600` as MAVProxy writes it). The
ground side sends its own GCS heartbeat once a second while it waits, so a vehicle on
`udpin` learns where to answer and a vehicle's GCS-lost failsafe stays quiet.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass

import fleetplan.mavlink  # noqa: F401  (MAVLink 2 before pymavlink loads)
from pymavlink import mavutil

from fleetplan.errors import UserError

mav = mavutil.mavlink
GCS_SYSTEM = 255
GCS_COMPONENT = mav.MAV_COMP_ID_MISSIONPLANNER
HEARTBEAT_PERIOD_S = 1.0


class LinkError(Exception):
    """The link or the vehicle failed: an expected event, reported with what happened."""

    def __init__(self, message: str, *, reason: str = "link", permanent: bool = False) -> None:
        super().__init__(message)
        self.reason = reason          # e.g. "no_heartbeat", "MAV_MISSION_NO_SPACE", "timeout"
        self.permanent = permanent    # retrying will not help (the vehicle said no for good)


@dataclass(frozen=True)
class Target:
    system: int
    component: int
    mav_type: int
    autopilot: int

    @property
    def type_name(self) -> str:
        e = mav.enums["MAV_TYPE"].get(self.mav_type)
        return e.name if e else str(self.mav_type)

    @property
    def autopilot_name(self) -> str:
        e = mav.enums["MAV_AUTOPILOT"].get(self.autopilot)
        return e.name if e else str(self.autopilot)


def open_connection(device: str, *, source_system: int = GCS_SYSTEM,
                    source_component: int = GCS_COMPONENT):
    """A pymavlink connection; a bad string is the user's error, named."""
    dev, baud = device, 57600
    if "," in device and not device.startswith(("udp", "tcp")):
        dev, _, b = device.rpartition(",")
        if not b.isdigit():
            raise UserError(f"'{device}': baud rate must be a number", key="device")
        baud = int(b)
    try:
        conn = mavutil.mavlink_connection(dev, baud=baud, source_system=source_system,
                                          source_component=source_component, autoreconnect=False)
    except Exception as exc:   # pymavlink raises socket, serial and its own errors here
        raise UserError(f"cannot open MAVLink connection '{device}': {exc}", key="device") from None
    if isinstance(conn, mavutil.mavtcp):
        # pymavlink prints "EOF on TCP socket" and carries on reading the closed socket (a busy
        # loop); a vehicle that closed its TCP link is a failed link, reported as such
        def eof():
            raise ConnectionError(f"{device}: the vehicle closed the TCP connection")
        conn.handle_eof = eof
        conn.handle_disconnect = eof
    return conn


class Link:
    """One vehicle over one connection, ground side. Sends are serialised (telemetry, commands
    and the mission protocol may share it from different threads)."""

    def __init__(self, conn, *, device: str = "") -> None:
        self.conn = conn
        self.device = device
        self.target: Target | None = None
        self._send_lock = threading.Lock()
        self._last_hb = 0.0
        self.last_heartbeat = None          # the vehicle's latest HEARTBEAT, and when (monotonic s)
        self.last_heartbeat_at: float | None = None
        self.backlog_types = {"STATUSTEXT", "TIMESYNC"}
        self._backlog: collections.deque = collections.deque(maxlen=64)

    @classmethod
    def open(cls, device: str, **kw) -> "Link":
        return cls(open_connection(device, **kw), device=device)

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass

    # --- sending -------------------------------------------------------------------------
    def send(self, name: str, *args) -> None:
        with self._send_lock:
            getattr(self.conn.mav, f"{name}_send")(*args)

    def gcs_heartbeat(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_hb >= HEARTBEAT_PERIOD_S:
            self._last_hb = now
            self.send("heartbeat", mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)

    # --- receiving -----------------------------------------------------------------------
    def recv(self, types, timeout_s: float):
        """The next message of `types` from the target (any sender before one is known), or None.

        Messages of `backlog_types` (STATUSTEXT: an event, not a state that the next one
        repeats) that arrive while someone waits for something else are kept for a later call."""
        wanted = {types} if isinstance(types, str) else set(types)
        for i, m in enumerate(self._backlog):
            if m.get_type() in wanted:
                del self._backlog[i]
                return m
        deadline = time.monotonic() + timeout_s
        while True:
            self.gcs_heartbeat()
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.25))
            except (OSError, ConnectionError) as exc:
                raise LinkError(f"{self.device}: link failed: {exc}") from None
            if msg is None:
                continue
            if self.target is not None and (msg.get_srcSystem() != self.target.system
                                            or msg.get_srcComponent() != self.target.component):
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.type != mav.MAV_TYPE_GCS and msg.autopilot != mav.MAV_AUTOPILOT_INVALID:
                # whoever reads the link, a vehicle heartbeat is proof of life for telemetry
                self.last_heartbeat, self.last_heartbeat_at = msg, time.monotonic()
            if kind in wanted:
                return msg
            if kind in self.backlog_types:
                self._backlog.append(msg)

    def wait_vehicle(self, timeout_s: float = 10.0, *, system: int | None = None) -> Target:
        """Wait for a vehicle's HEARTBEAT (ground stations' and companions' are not vehicles)."""
        self.gcs_heartbeat(force=True)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            hb = self.recv("HEARTBEAT", deadline - time.monotonic())
            if hb is None:
                break
            if hb.type == mav.MAV_TYPE_GCS or hb.autopilot == mav.MAV_AUTOPILOT_INVALID:
                continue
            if system is not None and hb.get_srcSystem() != system:
                continue
            self.target = Target(hb.get_srcSystem(), hb.get_srcComponent(), hb.type, hb.autopilot)
            return self.target
        raise LinkError(f"no vehicle heartbeat on {self.device or 'the link'} within {timeout_s:g} s "
                        "(wrong connection string or port, vehicle off, or radio/tether down)",
                        reason="no_heartbeat")
