"""Save what a vehicle holds as a `QGC WPL 110` file (pymavlink's mavwp writes it, as MAVProxy's
`wp save` does: 6 decimals), written whole or not at all."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from pymavlink import mavwp

from fleetplan.mavlink.link import mav
from fleetplan.mavlink.mission_items import MAV_MISSION_TYPE_MISSION, WireItem, legacy_xy


def wpl_loader(items: list[WireItem], *, target_system: int = 1, target_component: int = 1) -> mavwp.MAVWPLoader:
    loader = mavwp.MAVWPLoader(target_system=target_system, target_component=target_component)
    for it in items:
        x, y = legacy_xy(it)
        loader.add(mav.MAVLink_mission_item_message(target_system, target_component, it.seq, it.frame,
                                                    it.command, it.current, it.autocontinue, *it.params,
                                                    x, y, it.z, MAV_MISSION_TYPE_MISSION))
    return loader


def save_wpl(items: list[WireItem], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    os.close(fd)
    try:
        wpl_loader(items).save(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_wpl(path: str | Path) -> list[WireItem]:
    """A WPL file's items (through mavwp, as MAVProxy's `wp load` reads it)."""
    from fleetplan.mavlink.mission_items import from_message
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    return [from_message(loader.item(i)) for i in range(loader.count())]
