"""Helpers for the MAVLink tests: free loopback ports, a simulated vehicle on a thread, and
fault-injecting vehicle-side mission servers (lost items, a deaf vehicle, a dying link)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from dataclasses import replace

import fleetplan.mavlink  # noqa: F401
from fleetplan.mavlink.link import Link
from fleetplan.mavlink.vehicle import MissionServer, serve_mavlink_vehicle


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def sim_vehicle(**kw):
    """A simulated vehicle listening on udpin:127.0.0.1:PORT; yields (ground connection string, sub)."""
    port = free_udp_port()
    stop, box = threading.Event(), []
    th = threading.Thread(target=serve_mavlink_vehicle, args=(f"udpin:127.0.0.1:{port}",),
                          kwargs=dict(stop=stop, ready=box.append, **kw), daemon=True)
    th.start()
    deadline = time.monotonic() + 5
    while not box and time.monotonic() < deadline:
        time.sleep(0.01)
    try:
        yield f"udpout:127.0.0.1:{port}", box[0]
    finally:
        stop.set()
        th.join(3)


@contextlib.contextmanager
def ground_link(device: str, timeout_s: float = 5.0):
    link = Link.open(device)
    try:
        link.wait_vehicle(timeout_s)
        yield link
    finally:
        link.close()


class LossyServer(MissionServer):
    """Ignores the first arrival of each item in `lose` (lost in transit): the vehicle asks again."""

    def __init__(self, send, *, lose=(), **kw):
        super().__init__(send, **kw)
        self.lose = set(lose)
        self.arrivals: list[int] = []

    def handle(self, msg, now):
        if msg.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self.arrivals.append(msg.seq)
            if msg.seq in self.lose:
                self.lose.discard(msg.seq)
                return
        super().handle(msg, now)


class DyingLinkServer(MissionServer):
    """ArduPilot-like (items stored as they arrive); after item `die_after` the link goes dead:
    the vehicle's `silent` event is set for `dead_s` seconds (None: for good)."""

    def __init__(self, send, *, die_after: int, silent: threading.Event, dead_s: float | None, **kw):
        super().__init__(send, partial_writes=True, **kw)
        self.die_after, self.silent_event, self.dead_s = die_after, silent, dead_s
        self.died = False

    def handle(self, msg, now):
        super().handle(msg, now)
        if (not self.died and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == self.die_after):
            self.died = True
            self.silent_event.set()
            if self.dead_s is not None:
                t = threading.Timer(self.dead_s, self.silent_event.clear)
                t.daemon = True
                t.start()


class AlteringServer(MissionServer):
    """Stores every NAV item's altitude clamped to -5 m (a vehicle that changes what it is sent)."""

    def _commit(self, items):
        super()._commit([replace(it, z=max(it.z, -5.0)) if it.command == 16 else it for it in items])


class AckLosingServer(MissionServer):
    """Every final MISSION_ACK of an upload is lost on the way to the ground."""

    def _ack(self, peer, result):
        if result == 0 and not self.receiving and self.items:
            return
        super()._ack(peer, result)
