"""Exports of a plan for real vehicle stacks (MOOS-IvP, QGroundControl/ArduSub, MAVProxy) and people.

`write_exports(plan, spec, directory)` writes, per vehicle, `NAME.bhv` + `NAME.moos`,
`NAME.plan` and `NAME.waypoints`, and for the whole plan `schedule.csv`, `plan.geojson` and
`plan.png`. Frame conventions are in docs/exports.md.
"""

from __future__ import annotations

from pathlib import Path

from fleetplan.plan import Plan
from fleetplan.spec import SurveySpec


def write_exports(plan: Plan, spec: SurveySpec | None, directory: Path) -> list[Path]:
    """Write every export of `plan` into `directory` (which must exist); return the paths written."""
    directory = Path(directory)
    written: list[Path] = []
    for writer in _writers():
        written.extend(writer(plan, spec, directory))
    return written


def _writers():
    # Imported lazily so that a format being worked on cannot break `fleetplan plan` at import.
    from fleetplan.exports import moos, qgc, wpl, schedule, geojson, picture
    return (moos.write, qgc.write, wpl.write, schedule.write, geojson.write, picture.write)
