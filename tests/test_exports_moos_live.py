"""The exported .bhv/.moos run in real MOOS-IvP: MOOSDB, pHelmIvP, uSimMarineV22, pMarinePIDV22.

Skipped unless the MOOS-IvP apps are on PATH (or in $FLEETPLAN_MOOS_BIN): build them from
github.com/moos-ivp/moos-ivp (`./build-moos.sh -m --with-proj=off`, then in build/ivp
`make pHelmIvP uSimMarineV22 pMarinePIDV22 uPokeDB`). pHelmIvP refuses a behaviour file with an
unknown behaviour or parameter, so a run that completes is the proof that the export loads; the
log then shows the legs chaining in order and the simulated vehicle reaching each leg's end.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import socket
import subprocess
import time
from pathlib import Path

import pytest

from fleetplan.exports import moos
from fleetplan.exports.legs import leg_groups
from tests.plan_fixtures import synthetic_plan, synthetic_spec

APPS = ("MOOSDB", "pHelmIvP", "uSimMarineV22", "pMarinePIDV22", "uPokeDB", "pLogger")
WARP = 20


def _env() -> dict:
    env = dict(os.environ)
    extra = env.get("FLEETPLAN_MOOS_BIN")
    if extra:
        env["PATH"] = extra + os.pathsep + env.get("PATH", "")
    return env


pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(any(shutil.which(a, path=_env()["PATH"]) is None for a in APPS),
                       reason="needs MOOS-IvP apps on PATH or in $FLEETPLAN_MOOS_BIN: " + ", ".join(APPS)),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mission(fragment: str, port: int, start: tuple[float, float, float]) -> str:
    """The fragment plus a simulated AUV that turns at the same rate at any speed (the kayak
    model's default slows turns at low thrust, which stretches loiters the plan drew for an
    8 m turn radius) and a logger."""
    text = re.sub(r"^ServerPort\s*=.*$", f"ServerPort = {port}", fragment, flags=re.M)
    x, y, hdg = start
    return text + f"""
MOOSTimeWarp = {WARP}

ProcessConfig = uSimMarineV22
{{
  AppTick   = 10
  CommsTick = 10
  start_pos = x={x:.2f}, y={y:.2f}, heading={hdg:.0f}, speed=0
  prefix    = NAV
  turn_rate = 100
  turn_spd_map_null_rate = 100
  turn_spd_loss = 0
  thrust_map = 0:0, 50:1, 100:2
  buoyancy_rate        = 0.025
  max_depth_rate       = 1.0
  max_depth_rate_speed = 2.0
  default_water_depth  = 100
}}

ProcessConfig = pMarinePIDV22
{{
  AppTick   = 20
  CommsTick = 20
  depth_control = true
  active_start  = true
  yaw_pid_kp = 0.9
  yaw_pid_kd = 0.3
  yaw_pid_ki = 0.3
  yaw_pid_integral_limit = 0.07
  speed_pid_kp = 1.0
  speed_pid_kd = 0.0
  speed_pid_ki = 0.0
  speed_pid_integral_limit = 0.07
  pitch_pid_kp = 1.5
  pitch_pid_kd = 1.0
  pitch_pid_ki = 0
  pitch_pid_integral_limit = 0
  z_to_pitch_pid_kp = 0.12
  z_to_pitch_pid_kd = 0
  z_to_pitch_pid_ki = 0.004
  z_to_pitch_pid_integral_limit = 0.05
  maxrudder   = 100
  maxthrust   = 100
  maxpitch    = 15
  maxelevator = 13
  speed_factor = 50
}}

ProcessConfig = pLogger
{{
  AppTick   = 10
  CommsTick = 10
  File      = LOG
  PATH      = ./
  FileTimeStamp = false
  AsyncLog  = true
  WildCardLogging = true
  WildCardOmitPattern = *_STATUS
}}
"""


def _alog(path: Path) -> list[tuple[float, str, str]]:
    rows = []
    for line in path.read_text(errors="replace").splitlines():
        if not line or line.startswith("%"):
            continue
        parts = line.split(None, 3)
        if len(parts) == 4:
            try:
                rows.append((float(parts[0]), parts[1], parts[3].strip()))
            except ValueError:
                pass
    return rows


def _complete(d: Path) -> bool:
    return any(var == "MISSION" and val == "complete" for log in d.rglob("*.alog") for _, var, val in _alog(log))


def test_phelmivp_loads_the_export_and_flies_every_leg_in_order(tmp_path):
    plan = synthetic_plan()
    v = plan.vehicle("auv1")
    moos.write(plan, synthetic_spec(), tmp_path, frame="utm")  # a default MOOS build: USE_UTM=ON
    fragment = (tmp_path / "auv1.moos").read_text()
    w0, w1 = v.waypoints[0], v.waypoints[1]
    x0, y0 = moos.moos_xy([w0.lat, w1.lat], [w0.lon, w1.lon], plan.origin, frame="utm")
    hdg = math.degrees(math.atan2(x0[1] - x0[0], y0[1] - y0[0])) % 360
    (tmp_path / "mission.moos").write_text(_mission(fragment, _free_port(), (x0[0], y0[0], hdg)))
    env = _env()
    procs = []
    mission_s = v.waypoints[-1].t - v.waypoints[0].t
    try:
        for app in ("MOOSDB", "pLogger", "uSimMarineV22", "pMarinePIDV22", "pHelmIvP"):
            procs.append(subprocess.Popen([app, "mission.moos"], cwd=tmp_path, env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            time.sleep(0.3)
        time.sleep(1.0)
        helm = procs[-1]
        assert helm.poll() is None, "pHelmIvP exited: it rejected the behaviour file"
        subprocess.run(["uPokeDB", "mission.moos", "DEPLOY=true", "MOOS_MANUAL_OVERRIDE=false"],
                       cwd=tmp_path, env=env, timeout=20, capture_output=True)
        deadline = time.monotonic() + 3.0 * mission_s / WARP + 5.0
        while time.monotonic() < deadline and not _complete(tmp_path):
            time.sleep(0.5)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
    logs = sorted(tmp_path.rglob("*.alog"))
    assert logs, "pLogger wrote no log"
    rows = _alog(logs[0])
    legs = [int(float(val)) for _, var, val in rows if var == "LEG"]
    seen = [n for i, n in enumerate(legs) if i == 0 or legs[i - 1] != n]
    groups = leg_groups(v)
    assert seen == list(range(1, len(groups) + 2))
    assert ("MISSION", "complete") in [(var, val) for _, var, val in rows]
    # Between two legs pHelmIvP runs one iteration in which the finished leg's depth objective is
    # alone ("MissingDecVars", posted as BHV_ERROR) and holds the previous decision for it; that
    # is the only error allowed, and the vehicle never stops before the mission is complete.
    t_legs = [t for t, var, _ in rows if var == "LEG"]
    for t, var, val in rows:
        if var == "BHV_ERROR":
            assert val.startswith("MissingDecVars") and min(abs(t - tl) for tl in t_legs) < 0.5, (t, val)
    t_deploy = min(t for t, var, val in rows if var == "MODE" and val.endswith("SURVEYING"))
    t_done = min(t for t, var, val in rows if var == "MISSION" and val == "complete")
    assert all(float(val) > 0 for t, var, val in rows
               if var == "DESIRED_SPEED" and t_deploy + 1.0 < t < t_done)
    # the vehicle reached each leg's end (within the capture radius plus a turn's overshoot)
    nav = {}
    for t, var, val in rows:
        if var in ("NAV_X", "NAV_Y", "NAV_DEPTH"):
            nav.setdefault(var, []).append((t, float(val)))
    xs, ys = [p for _, p in nav["NAV_X"]], [p for _, p in nav["NAV_Y"]]
    n = min(len(xs), len(ys))
    for g in groups:
        e = g.last.end
        gx, gy = moos.moos_xy([e.lat], [e.lon], plan.origin, frame="utm")
        best = min(math.hypot(xs[i] - gx[0], ys[i] - gy[0]) for i in range(n))
        assert best < moos.SLIP_RADIUS_M + 2.0, f"leg {g.number} end missed by {best:.1f} m"
    assert max(d for _, d in nav["NAV_DEPTH"]) > 0.8 * max(w.depth for w in v.waypoints)
