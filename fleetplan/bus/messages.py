"""Message schemas: every payload is a JSON object whose `schema` names its type and version.

`validate(msg)` checks the fields a receiver relies on; a malformed or unknown message raises
`BadMessage`, which receivers count and drop.
"""

from __future__ import annotations

import math
from numbers import Real

NUM, STR, INT, BOOL, DICT, LIST, OPT_NUM, OPT_INT, OPT_STR = (
    "num", "str", "int", "bool", "dict", "list", "num?", "int?", "str?")

SCHEMAS: dict[str, dict[str, str]] = {
    # a vehicle's behaviour set, delivered by the dispatcher (request/reply, acknowledged)
    "fleetplan.mission/1": {"vehicle": STR, "plan_id": STR, "bhv": STR, "epoch": STR,
                            "origin": DICT},
    "fleetplan.ack/1": {"vehicle": STR, "plan_id": STR, "ok": BOOL, "reason": STR},
    # commands: DEPLOY, HOLD, RESUME, ABORT, RETURN, UPDATE (behaviour `updates`)
    "fleetplan.cmd/1": {"command": STR, "vehicle": STR, "updates": DICT},
    "fleetplan.nav/1": {"name": STR, "t": NUM, "north": NUM, "east": NUM, "depth": NUM,
                        "heading_deg": NUM, "speed": NUM, "mode": STR},
    "fleetplan.status/1": {"name": STR, "t": NUM, "state": STR, "leg": OPT_STR, "pass": OPT_INT,
                           "lane": OPT_INT, "rejected_messages": INT},
    "fleetplan.shipnav/1": {"t": NUM, "north": NUM, "east": NUM, "heading_deg": NUM, "speed": NUM},
    # dry runs (fleetplan.fleet): the simulator's lockstep with each agent, one request per tick
    # carrying every reading and message that reached the vehicle, answered with its actuators
    "fleetplan.step/1": {"vehicle": STR, "t": NUM, "readings": LIST, "inbox": LIST},
    # one tick's step/1 for every vehicle at once (fleetplan.fleet.lockstep: with `tick`, and
    # `at`, each vehicle's byte range in `steps`), answered by act/1 with the same `tick`
    "fleetplan.steps/1": {"t": NUM, "steps": DICT, "tick": OPT_INT},
    "fleetplan.act/1": {"vehicle": STR, "t": NUM, "rpm": NUM, "rudder_rad": NUM, "elevator_rad": NUM,
                        "done": BOOL, "tick": OPT_INT},
    "fleetplan.clock/1": {"t": NUM},
    # the dispatcher's account of the fleet (status queryable, status log lines)
    "fleetplan.fleet/1": {"t": NUM, "vehicles": DICT, "lost": LIST, "retimed": LIST},
}
COMMANDS = ("DEPLOY", "HOLD", "RESUME", "ABORT", "RETURN", "UPDATE")


class BadMessage(Exception):
    pass


def _ok(kind: str, v) -> bool:
    if kind.endswith("?"):
        if v is None:
            return True
        kind = kind[:-1]
    if kind == NUM:
        return isinstance(v, Real) and not isinstance(v, bool) and math.isfinite(v)
    if kind == INT:
        return isinstance(v, int) and not isinstance(v, bool)
    return isinstance(v, {STR: str, BOOL: bool, DICT: dict, LIST: list}[kind])


def validate(msg: object, *, expect: str | None = None) -> dict:
    if not isinstance(msg, dict):
        raise BadMessage("payload is not a JSON object")
    schema = msg.get("schema")
    if schema not in SCHEMAS:
        raise BadMessage(f"unknown schema {schema!r}")
    if expect is not None and schema != expect:
        raise BadMessage(f"expected {expect}, got {schema}")
    for key, kind in SCHEMAS[schema].items():
        if key not in msg and not kind.endswith("?"):
            raise BadMessage(f"{schema}: missing '{key}'")
        if key in msg and not _ok(kind, msg[key]):
            raise BadMessage(f"{schema}: '{key}' must be {kind.rstrip('?')}")
    if schema == "fleetplan.cmd/1" and msg["command"] not in COMMANDS:
        raise BadMessage(f"unknown command {msg['command']!r}")
    return msg


def nav(name: str, t: float, north: float, east: float, depth: float, heading_deg: float,
        speed: float, mode: str, **extra) -> dict:
    return {"schema": "fleetplan.nav/1", "name": name, "t": t, "north": north, "east": east,
            "depth": depth, "heading_deg": heading_deg, "speed": speed, "mode": mode, **extra}


def command(command: str, vehicle: str = "*", updates: dict | None = None, **extra) -> dict:
    return {"schema": "fleetplan.cmd/1", "command": command, "vehicle": vehicle,
            "updates": updates or {}, **extra}
