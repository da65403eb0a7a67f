"""MOOS-IvP export: NAME.bhv / NAME.moos are what pHelmIvP loads, in MOOS's local frame."""

from __future__ import annotations

import math
import re

import numpy as np
import pyproj
import pytest

from fleetplan.exports import moos
from fleetplan.exports.legs import MIN_LEG_M, SPEED_TOLERANCE_MPS, leg_groups
from fleetplan.geodesy import Origin
from tests.conftest import shared_path
from tests.plan_fixtures import synthetic_plan, synthetic_spec


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("moos")
    plan = synthetic_plan()
    paths = moos.write(plan, synthetic_spec(), d)
    return plan, d, paths


# --- a reader of the MOOS-IvP behaviour-file grammar, independent of the exporter -----------

def blocks(text: str) -> tuple[list[str], list[tuple[str, list[tuple[str, str]]]]]:
    """(top-level lines, [(BHV_Kind, [(param, value), ...])]) as pHelmIvP's populator reads them."""
    top, bhvs, cur, kind, depth_set = [], [], None, None, False
    for raw in text.splitlines():
        line = raw.split("//", 1)[0].strip()
        if not line:
            continue
        if cur is None and not depth_set and re.match(r"(?i)behavior\s*=", line):
            kind = line.split("=", 1)[1].strip()
            continue
        if line == "{" and kind is not None:
            cur = []
            continue
        if line == "}" and cur is not None:
            bhvs.append((kind, cur))
            cur, kind = None, None
            continue
        if cur is not None:
            k, eq, v = line.partition("=")
            assert eq, f"behaviour parameter without '=': {raw!r}"
            cur.append((k.strip().lower(), v.strip()))
            continue
        if line.lower().startswith("set ") and line.endswith("{"):
            depth_set = True
        elif depth_set and line.startswith("}"):
            depth_set = False
        top.append(line)
    assert cur is None and kind is None, "unclosed behaviour block"
    return top, bhvs


def values(params, key):
    return [v for k, v in params if k == key]


def one(params, key):
    v = values(params, key)
    assert len(v) == 1, f"{key}: {v}"
    return v[0]


def points(s: str) -> np.ndarray:
    return np.array([[float(a) for a in p.split(",")] for p in s.split(":")])


def waypoint_behaviours(text):
    return [(p, int(re.fullmatch(r"LEG == (\d+)", c).group(1)))
            for kind, p in blocks(text)[1] if kind == "BHV_Waypoint"
            for c in values(p, "condition") if c.startswith("LEG ==")]


# --- frame ---------------------------------------------------------------------------------

def _leg_ends(v):
    ends = []
    for g in leg_groups(v):
        if g.number == 1:
            ends.append(g.first.start)
        ends += [s.end for s in g.segments]
    return np.array([w.east for w in ends]), np.array([w.north for w in ends])


def test_bhv_points_are_the_plans_local_frame_x_east_y_north(exported):
    """CONTRACTS.md: x east, y north, metres about the plan origin — the plan's own north/east."""
    plan, d, _ = exported
    v = plan.vehicles[0]
    got = np.vstack([points(one(p, "points")) for p, _ in waypoint_behaviours((d / f"{v.name}.bhv").read_text())])
    e, n = _leg_ends(v)
    assert got.shape == (len(e), 2)
    np.testing.assert_allclose(got[:, 0], e, atol=0.01)   # the file's 2-decimal rounding
    np.testing.assert_allclose(got[:, 1], n, atol=0.01)


def test_utm_frame_export_matches_a_default_moos_build(exported):
    """frame=utm, as a default (USE_UTM) MOOS build computes NAV_X/Y: the plan's tangent-plane
    (east, north) turned by the meridian convergence and scaled by the UTM point scale factor,
    both taken from PROJ independently of the exporter."""
    plan, _, _ = exported
    o = plan.origin
    f = pyproj.Proj(proj="utm", zone=moos.utm_zone(o.lat, o.lon), ellps="WGS84").get_factors(o.lon, o.lat)
    gamma = math.radians(f.meridian_convergence)   # PROJ: angle from true north to grid north
    k = f.meridional_scale
    v = plan.vehicles[0]
    text = moos.bhv_text(plan, v, frame="utm")
    got = np.vstack([points(one(p, "points")) for p, _ in waypoint_behaviours(text)])
    e, n = _leg_ends(v)
    # UTM grid axes are the true axes turned by -gamma (grid north = true north - gamma)
    x = k * (e * math.cos(gamma) - n * math.sin(gamma))
    y = k * (e * math.sin(gamma) + n * math.cos(gamma))
    np.testing.assert_allclose(got[:, 0], x, atol=0.02)   # 2 cm over ~150 m: map projection, not guesswork
    np.testing.assert_allclose(got[:, 1], y, atol=0.02)
    assert abs(gamma) > math.radians(0.1), "the test site should show a convergence the export must handle"


def test_local_grid_frame_follows_moosgeodesy_flat_earth_to_a_centimetre_near_origin():
    o = Origin(47.98, -116.56)
    lat = [47.98 + 100 / 111_200, 47.98]
    lon = [-116.56, -116.56 + 100 / (111_320 * math.cos(math.radians(47.98)))]
    x, y = moos.moos_xy(lat, lon, o, frame="local_grid")
    assert abs(x[0]) < 1e-9 and abs(y[1]) < 1e-9
    assert abs(y[0] - 100) < 0.5 and abs(x[1] - 100) < 0.5


def test_moos_fragment_sets_the_plan_origin_community_and_behaviour_file(exported):
    plan, d, _ = exported
    for v in plan.vehicles:
        text = (d / f"{v.name}.moos").read_text()
        kv = dict(re.findall(r"^\s*(\w+)\s*=\s*(\S+)", text, re.M))
        assert float(kv["LatOrigin"]) == pytest.approx(plan.origin.lat, abs=1e-9)
        assert float(kv["LongOrigin"]) == pytest.approx(plan.origin.lon, abs=1e-9)
        assert kv["Community"] == v.name
        helm = re.search(r"ProcessConfig\s*=\s*pHelmIvP\s*\{(.*?)\}", text, re.S).group(1)
        assert re.search(rf"behaviors\s*=\s*{v.name}\.bhv", helm)
        # the helm clips a behaviour's speed to the domain: the domain must cover every leg speed
        lo, hi, n = re.search(r"domain\s*=\s*speed:([\d.]+):([\d.]+):(\d+)", helm).groups()
        assert float(hi) >= max(w.speed for w in v.waypoints)
        assert (float(hi) - float(lo)) / (int(n) - 1) <= 0.01 + 1e-9
        dlo, dhi, _ = re.search(r"domain\s*=\s*depth:([\d.]+):([\d.]+):(\d+)", helm).groups()
        assert float(dhi) >= max(w.depth for w in v.waypoints)


def test_bhv_header_comment_names_the_frame_and_origin(exported):
    plan, d, _ = exported
    head = "\n".join(l for l in (d / "auv1.bhv").read_text().splitlines()[:12] if l.startswith("//"))
    assert "x = east" in head and "y = north" in head
    assert f"LatOrigin = {plan.origin.lat:.9f}" in head and f"LongOrigin = {plan.origin.lon:.9f}" in head


# --- legs chain, speeds, depth -------------------------------------------------------------

def test_waypoint_behaviours_chain_through_a_leg_counter_in_plan_order(exported):
    plan, d, _ = exported
    for v in plan.vehicles:
        text = (d / f"{v.name}.bhv").read_text()
        top, _ = blocks(text)
        assert "initialize LEG = 1" in [re.sub(r"\s+", " ", t) for t in top]
        legs = waypoint_behaviours(text)
        numbers = [n for _, n in legs]
        assert numbers == list(range(1, len(leg_groups(v)) + 1))
        for p, n in legs:
            assert f"LEG = {n + 1}" in values(p, "endflag")
            assert "MODE == SURVEYING" in values(p, "condition")


def test_each_leg_behaviour_flies_its_plan_speed(exported):
    plan, d, _ = exported
    for v in plan.vehicles:
        legs = waypoint_behaviours((d / f"{v.name}.bhv").read_text())
        for (p, n), g in zip(legs, leg_groups(v)):
            assert float(one(p, "speed")) == pytest.approx(g.speed_mps, abs=1e-3)
            for s in g.segments:
                if s.length_m >= MIN_LEG_M:
                    assert abs(s.speed_mps - g.speed_mps) <= SPEED_TOLERANCE_MPS + 1e-9
        speeds = {round(g.speed_mps, 3) for g in leg_groups(v)}
        assert len(speeds) >= 3, "fixture should change speed several times"


def test_each_leg_at_its_speed_takes_its_planned_time(exported):
    """The helm has no clock: the plan's timing survives only if length / speed = duration."""
    plan, _, _ = exported
    for v in plan.vehicles:
        for g in leg_groups(v):
            assert g.path_m / g.speed_mps == pytest.approx(g.t_end - g.t_start, rel=0.01, abs=0.5)


def test_each_leg_has_a_constant_depth_under_the_same_conditions_at_its_planned_depth(exported):
    """Paired conditions: between two legs nothing runs for one helm iteration, which pHelmIvP
    bridges silently; a depth objective alone there would be a MissingDecVars BHV_ERROR."""
    plan, d, _ = exported
    for v in plan.vehicles:
        _, bhvs = blocks((d / f"{v.name}.bhv").read_text())
        depth_of: dict[int, float] = {}
        for kind, p in bhvs:
            if kind != "BHV_ConstantDepth" or "MODE == SURVEYING" not in values(p, "condition"):
                continue
            assert one(p, "duration") == "no-time-limit"   # the behaviour's default is 0: instant timeout
            (n,) = [int(c.split("==")[1]) for c in values(p, "condition") if c.startswith("LEG ==")]
            assert n not in depth_of
            depth_of[n] = float(one(p, "depth"))
        groups = leg_groups(v)
        assert sorted(depth_of) == [g.number for g in groups]
        for g in groups:
            assert depth_of[g.number] == pytest.approx(g.depth_m, abs=0.01)


def test_capture_and_slip_radius_suit_a_one_metre_auv(exported):
    plan, d, _ = exported
    for kind, p in blocks((d / "auv1.bhv").read_text())[1]:
        if kind == "BHV_Waypoint":
            cr, sr = float(one(p, "capture_radius")), float(one(p, "slip_radius"))
            assert 0.5 <= cr <= 5.0 and cr < sr <= 10.0


def test_return_flag_sends_the_vehicle_to_the_recovery_point(exported):
    plan, d, _ = exported
    v = plan.vehicles[0]
    _, bhvs = blocks((d / f"{v.name}.bhv").read_text())
    ret = [p for kind, p in bhvs if kind == "BHV_Waypoint" and "MODE == RETURNING" in values(p, "condition")]
    assert len(ret) == 1
    last = v.waypoints[-1]
    x, y = moos.moos_xy([last.lat], [last.lon], plan.origin)
    np.testing.assert_allclose(points(one(ret[0], "points"))[0], [x[0], y[0]], atol=0.01)


# --- MOOS-IvP syntax, with the real mission files as the reference --------------------------

REAL = ["s1_alpha__alpha.bhv", "s4_delta__delta.bhv", "s7_golf__golf.bhv", "s10_juliet__juliet.bhv",
        "s11_kilo__kilo.bhv", "minicourse__s13_alpha__alpha.bhv", "x1_legs__alpha.bhv",
        "station-keep-uuv__davis.bhv", "s2_bravo__bravo.bhv", "s3_charlie__charlie.bhv"]


def test_bhv_uses_only_grammar_and_parameters_found_in_real_moos_ivp_missions(exported):
    """Every top-level statement form and every (behaviour, parameter) pair in the export is
    one that real MOOS-IvP mission files use: nothing invented that pHelmIvP would reject."""
    known: dict[str, set[str]] = {}
    top_forms = set()
    for name in REAL:
        top, bhvs = blocks(shared_path("moos-ivp", name).read_text())
        for t in top:
            top_forms.add(t.split()[0].lower())
        for kind, p in bhvs:
            known.setdefault(kind, set()).update(k for k, _ in p)
    plan, d, _ = exported
    top, bhvs = blocks((d / "auv1.bhv").read_text())
    for t in top:
        assert t.split()[0].lower() in top_forms | {"}"}, t
    for kind, p in bhvs:
        assert kind in known, f"{kind} is not a behaviour the reference missions use"
        unknown = {k for k, _ in p} - known[kind]
        assert not unknown, f"{kind} parameters not seen in real missions: {unknown}"


def test_bhv_conditions_use_moos_logic_relations(exported):
    _, d, _ = exported
    rel = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\s*(==|=|!=|>=|<=|>|<)\s*\S+$")
    for _, p in blocks((d / "auv1.bhv").read_text())[1]:
        for c in values(p, "condition"):
            assert rel.match(c), c
        for f in values(p, "endflag"):
            assert re.match(r"^[A-Za-z_][A-Za-z0-9_]*\s*=\s*\S+$", f), f
