"""A short mission for the fleet tests: three AUVs, three passes about 200 s apart.

The bundled ship track's generator (missions/bundled/make_track.py) with shorter legs and
tighter turns, and the bundled survey spec cut down to three lanes and no calibration circle.
"""

from __future__ import annotations

import contextlib
import re
import socket
from pathlib import Path

from tests.conftest import MISSIONS


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def small_mission(directory: Path) -> tuple[Path, Path]:
    import importlib.util

    spec_path = MISSIONS / "bundled" / "make_track.py"
    mod_spec = importlib.util.spec_from_file_location("fleet_make_track", spec_path)
    mt = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mt)
    directory.mkdir(parents=True, exist_ok=True)
    track = directory / "ship_track.csv"
    mt.write_csv(track, *mt.make(headings_deg=(0.0, 90.0, 180.0), half_leg_m=110.0, turn_radius_m=70.0,
                                lead_in_m=60.0, run_off_m=60.0))
    text = (MISSIONS / "bundled" / "survey.toml").read_text()
    text = re.sub(r"headings_deg = \[[^\]]*\]", "headings_deg = [0, 90, 180]", text)
    text = re.sub(r"lanes = 7", "lanes = 3", text)
    text = re.sub(r"calibration = true", "calibration = false", text)
    text = re.sub(r"extent_m = \[[^\]]*\]", "extent_m = [-40.0, 40.0]", text)
    text = re.sub(r"vehicles = 7", "vehicles = 3", text)
    text = re.sub(r"launch = \{[^}]*\}", "launch = { lat = 47.99380, lon = -116.53500 }", text)
    survey = directory / "survey.toml"
    survey.write_text(text)
    return track, survey


def plan_small(directory: Path) -> Path:
    from fleetplan.commands.plan import plan_to_directory

    track, survey = small_mission(directory / "mission")
    out = directory / "plan"
    plan_to_directory(track, survey, out, optimise=False)
    return out


@contextlib.contextmanager
def live_fleet(plan_dir: Path, key: bytes, fleet: str = "alpha"):
    """A router, one client-mode agent per vehicle and a client-mode dispatcher on loopback,
    everyone's clock a minute before the first pass (the plan's epoch is in the past)."""
    from fleetplan.bus.session import open_session
    from fleetplan.clock import SimClock
    from fleetplan.fleet.agent_node import AgentNode
    from fleetplan.fleet.dispatcher import Dispatcher
    from fleetplan.plan import read_plan

    ep = free_endpoint()
    router = open_session(mode="router", listen=[ep])
    plan = read_plan(plan_dir)
    clock = SimClock(plan.passes[0].t_gate - 60.0)
    agents = [AgentNode(v.name, fleet, key, connect=[ep], clock=clock) for v in plan.vehicles]
    d = Dispatcher(plan, fleet, key, connect=[ep], terminal=False, clock=clock)
    try:
        yield ep, plan, agents, d
    finally:
        d.close()
        for a in agents:
            a.close()
        router.close()
