"""MAVLink vehicles in a dispatch: which vehicles are MAVLink (a mapping), and their bridges.

For `fleetplan dispatch … --mavlink NAME=CONNECTION` (repeatable) or `--mavlink-map FILE`
(TOML: a `[mavlink]` table of `NAME = "CONNECTION"`):

    mapping = parse_mapping(args.mavlink) | read_mapping_file(args.mavlink_map)
    bridges, failed = start_bridges(plan, mapping, session=s, fleet=fleet, key=key, clock=clock,
                                    verifier=Verifier(key, fleet), command_senders={"dispatch"})
    # bridges: {name: MavlinkBridge} loaded, verified and publishing; failed: {name: reason}

Every vehicle is connected and loaded in parallel (a radio link takes seconds per mission);
a vehicle that fails is reported with its reason and left out, never half-loaded.
"""

from __future__ import annotations

import threading
import tomllib
from pathlib import Path

from fleetplan.bus import keys
from fleetplan.bus.auth import Signer
from fleetplan.errors import UserError
from fleetplan.mavlink.link import LinkError
from fleetplan.plan import Plan


def parse_mapping(entries, *, plan: Plan | None = None) -> dict[str, str]:
    """`["auv3=udpout:10.0.0.13:14550", ...]` -> {"auv3": "udpout:10.0.0.13:14550"}."""
    out: dict[str, str] = {}
    for e in entries or ():
        name, sep, device = str(e).partition("=")
        name, device = name.strip(), device.strip()
        if not sep or not name or not device:
            raise UserError(f"--mavlink '{e}' must be NAME=CONNECTION (e.g. auv3=udpout:10.0.0.13:14550)",
                            key="mavlink")
        _check(name, plan, key="mavlink")
        if name in out:
            raise UserError(f"vehicle '{name}' is mapped twice", key="mavlink")
        out[name] = device
    return out


def read_mapping_file(path: str | Path | None, *, plan: Plan | None = None) -> dict[str, str]:
    if path is None:
        return {}
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"cannot read: {exc.strerror or exc}", path=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"invalid TOML: {exc}", path=path) from None
    table = doc.get("mavlink", doc)
    if not isinstance(table, dict):
        raise UserError("[mavlink] must be a table of NAME = \"CONNECTION\"", path=path, key="mavlink")
    out = {}
    for name, device in table.items():
        if not isinstance(device, str) or not device.strip():
            raise UserError("must be a connection string like \"udpout:10.0.0.13:14550\"", path=path,
                            key=f"mavlink.{name}")
        _check(name, plan, path=path, key=f"mavlink.{name}")
        out[name] = device.strip()
    return out


def _check(name: str, plan: Plan | None, **where) -> None:
    try:
        keys.check_name("vehicle", name)
    except ValueError as exc:
        raise UserError(str(exc), **where) from None
    if plan is not None and name not in {v.name for v in plan.vehicles}:
        raise UserError(f"vehicle '{name}' is not in the plan", **where)


def start_bridges(plan: Plan, mapping: dict[str, str], *, session, fleet: str, key: bytes, clock,
                  verifier=None, command_senders=None, load: bool = True, **bridge_kw):
    """Connect, load (upload + verify) and start one MavlinkBridge per mapped vehicle, in parallel.
    Returns ({name: bridge}, {name: reason}) for those that are up and those that failed."""
    from fleetplan.mavlink.bridge import MavlinkBridge

    bridges, failed, lock = {}, {}, threading.Lock()

    def bring_up(name: str, device: str) -> None:
        b = MavlinkBridge(name, device, plan, session=session, fleet=fleet,
                          signer=Signer(key, fleet, name), clock=clock, verifier=verifier,
                          command_senders=command_senders, **bridge_kw)
        try:
            b.connect()
            if load:
                b.load()
            b.start()
        except (LinkError, UserError) as exc:
            b.close()
            with lock:
                failed[name] = str(exc)
            return
        with lock:
            bridges[name] = b

    threads = [threading.Thread(target=bring_up, args=item, daemon=True) for item in mapping.items()]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return bridges, failed
