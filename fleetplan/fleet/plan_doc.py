"""A Plan from plan.json's JSON object in memory, as a mission message or the plan query carries it.

`fleetplan.plan.read_plan` reads a file; a vehicle that receives its part of the plan inside
its mission would otherwise write it out and read it back (measured: 6.5 ms of the agent's
~20 ms between a mission's arrival and its acknowledgement, for the bundled mission's 136 kB).
This builds the same `Plan` read_plan would from the same object (see the test that compares
them), and reports a malformed plan as a malformed message, never a crash.
"""

from __future__ import annotations

import numpy as np

from fleetplan.bus.messages import BadMessage
from fleetplan.geodesy import Origin
from fleetplan.plan import LEGS, PLAN_FORMAT, GridPoint, Pass, Plan, VehiclePlan, Waypoint, parse_epoch
from fleetplan.track import LocalTrack

_KNOWN = {"format", "epoch", "origin", "ship", "passes", "vehicles", "grid", "summary", "survey"}
_PASS = ("index", "heading_deg", "t_gate", "direction")


def _waypoint(w: dict) -> Waypoint:
    leg = str(w["leg"])
    if leg not in LEGS:
        raise ValueError(f"unknown leg '{leg}'")
    p, lane = w.get("pass"), w.get("lane")
    return Waypoint(float(w["t"]), float(w["north"]), float(w["east"]), float(w["depth"]),
                    float(w["lat"]), float(w["lon"]), float(w["speed"]), leg,
                    None if p is None else int(p), None if lane is None else int(lane))


def plan_from_doc(doc: dict) -> Plan:
    """The Plan of plan.json's object `doc`, or `BadMessage` saying what is wrong with it."""
    if not isinstance(doc, dict) or doc.get("format") != PLAN_FORMAT:
        raise BadMessage(f"plan: 'format' must be '{PLAN_FORMAT}'")
    try:
        epoch = parse_epoch(doc["epoch"])
        origin = Origin(float(doc["origin"]["lat"]), float(doc["origin"]["lon"]))
        ship = dict(doc["ship"])
        track = np.array(ship.pop("track"), float).reshape(-1, 4)
        passes = tuple(Pass(int(p["index"]), float(p["heading_deg"]), float(p["t_gate"]), str(p["direction"]),
                            {k: v for k, v in p.items() if k not in _PASS}) for p in doc["passes"])
        vehicles = tuple(VehiclePlan(str(v["name"]), tuple(_waypoint(w) for w in v["waypoints"]))
                         for v in doc["vehicles"])
        grid = tuple(GridPoint(int(g["pass"]), int(g["lane"]), str(g["vehicle"]), float(g["x"]), float(g["y"]),
                               float(g["depth"]), float(g["t"])) for g in doc["grid"])
        return Plan(epoch=epoch, origin=origin,
                    ship_track=LocalTrack(t=track[:, 0], north=track[:, 1], east=track[:, 2],
                                          heading_deg=track[:, 3]),
                    passes=passes, vehicles=vehicles, grid=grid, summary=dict(doc.get("summary", {})),
                    ship=ship, survey=dict(doc.get("survey", {})),
                    extra={k: v for k, v in doc.items() if k not in _KNOWN})
    except KeyError as exc:
        raise BadMessage(f"plan: missing {exc}") from None
    except Exception as exc:      # noqa: BLE001 — TypeError, ValueError, UserError (epoch): all malformed
        raise BadMessage(f"plan: malformed ({exc})") from None
