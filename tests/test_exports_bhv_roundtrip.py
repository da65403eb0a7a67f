"""The .bhv export read back by the project's own MOOS-syntax reader (behaviors/bhv.py), and
flown by its helm: the same points and speeds, and the legs chain to the end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetplan.exports import moos
from fleetplan.exports.legs import leg_groups
from tests.plan_fixtures import synthetic_plan, synthetic_spec

bhv = pytest.importorskip("behaviors.bhv")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("bhv_roundtrip")
    plan = synthetic_plan()
    moos.write(plan, synthetic_spec(), d)
    return plan, d


def _pts(text: str) -> np.ndarray:
    return np.array([[float(c) for c in p.split(",")] for p in text.split(":")])


def test_reader_parses_the_export_into_the_same_legs_points_and_speeds(exported):
    plan, d = exported
    for v in plan.vehicles:
        f = bhv.read_bhv_file(d / f"{v.name}.bhv")
        assert ("LEG", "1") in [(var, val) for var, val, _, _ in f.initialize]
        assert {e.var for e in f.modes.entries} == {"MODE"}
        legs = [b for b in f.behaviors if b.kind == "BHV_Waypoint"
                and any(c.startswith("LEG ==") for c in b.values("condition"))]
        groups = leg_groups(v)
        assert len(legs) == len(groups)
        for b, g in zip(legs, groups):
            assert b.values("condition") == ["MODE == SURVEYING", f"LEG == {g.number}"]
            assert float(b.values("speed")[0]) == pytest.approx(g.speed_mps, abs=1e-3)
            wps = ([g.first.start] if g.number == 1 else []) + [s.end for s in g.segments]
            x, y = moos.moos_xy([w.lat for w in wps], [w.lon for w in wps], plan.origin)
            np.testing.assert_allclose(_pts(b.values("points")[0]), np.column_stack([x, y]), atol=0.006)


def test_helm_flies_every_leg_in_order_and_completes_the_mission(exported):
    """Closed loop: the project's helm on the exported file, a point-mass AUV that turns at
    a finite rate and holds the commanded speed; every leg runs once, in order, near its speed."""
    plan, d = exported
    f = bhv.read_bhv_file(d / "auv1.bhv")
    try:
        from behaviors.objective import Domain
        helm = bhv.load_helm(f, domain=Domain(max_speed_mps=2.5, speed_step_mps=0.05,
                                              max_depth_m=30.0, depth_step_m=0.5))
    except ImportError as exc:   # the helm's behaviour set is still being written
        pytest.skip(f"behaviors helm not complete yet: {exc}")
    v = plan.vehicle("auv1")
    groups = leg_groups(v)
    x0, y0 = moos.moos_xy([v.waypoints[0].lat], [v.waypoints[0].lon], plan.origin)
    x, y, hdg, depth, spd = float(x0[0]), float(y0[0]), 90.0, 0.0, 0.0
    dt, t = 0.5, v.waypoints[0].t
    turn_rate_dps = 12.0          # about a 7 m turn radius at 1.5 m/s
    seen, speeds = [], {}
    helm.step(t)
    helm.post("DEPLOY", "true")
    t_end = v.waypoints[-1].t + 0.5 * (v.waypoints[-1].t - v.waypoints[0].t)
    while t < t_end and helm.bb.get("MISSION") != "complete":
        helm.bb.set_nav(x, y, hdg, spd, depth)
        dec = helm.step(t)
        leg = int(helm.bb.num("LEG", 0))
        if not seen or seen[-1] != leg:
            seen.append(leg)
        if dec.ok and dec.heading_deg is not None:
            err = (dec.heading_deg - hdg + 180.0) % 360.0 - 180.0
            hdg = (hdg + max(-turn_rate_dps * dt, min(turn_rate_dps * dt, err))) % 360.0
            spd = dec.speed_mps or 0.0
            speeds.setdefault(leg, []).append(spd)
            x += spd * dt * math.sin(math.radians(hdg))
            y += spd * dt * math.cos(math.radians(hdg))
            if dec.depth_m is not None:
                depth += max(-0.5 * dt, min(0.5 * dt, dec.depth_m - depth))
        t += dt
    assert helm.bb.get("MISSION") == "complete"
    assert seen == list(range(1, len(groups) + 2))
    for g in groups:
        assert np.median(speeds[g.number]) == pytest.approx(g.speed_mps, abs=0.06)
    last = v.waypoints[-1]
    lx, ly = moos.moos_xy([last.lat], [last.lon], plan.origin)
    assert math.hypot(x - lx[0], y - ly[0]) < 5.0

