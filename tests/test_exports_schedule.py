"""schedule.csv: one row per leg (segment between consecutive waypoints) per vehicle."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from fleetplan.csvio import read_csv
from fleetplan.exports import moos, schedule
from tests.plan_fixtures import synthetic_plan, synthetic_spec

NUM = ["seq", "t_start", "t_end", "duration_s", "speed_mps", "length_m", "path_m", "start_north", "start_east",
       "start_depth", "end_north", "end_east", "end_depth", "start_lat", "start_lon", "end_lat", "end_lon"]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    d = tmp_path_factory.mktemp("schedule")
    plan = synthetic_plan()
    schedule.write(plan, synthetic_spec(), d)
    moos.write(plan, synthetic_spec(), d)
    t = read_csv(d / "schedule.csv", required=["vehicle", "leg", "pass", "lane", "bhv_leg", *NUM],
                 text_columns=["vehicle", "leg", "pass", "lane", "bhv_leg"])
    return plan, d, t


def test_one_row_per_leg_per_vehicle(table):
    plan, _, t = table
    for v in plan.vehicles:
        assert int(np.sum(t["vehicle"] == v.name)) == len(v.waypoints) - 1


def test_rows_start_and_end_at_consecutive_waypoints(table):
    plan, _, t = table
    for v in plan.vehicles:
        rows = np.flatnonzero(t["vehicle"] == v.name)
        for r in rows:
            k = int(t["seq"][r])
            a, b = v.waypoints[k], v.waypoints[k + 1]
            assert t["leg"][r] == a.leg
            assert (t["pass"][r], t["lane"][r]) == ("" if a.pass_index is None else str(a.pass_index),
                                                   "" if a.lane is None else str(a.lane))
            assert t["t_start"][r] == pytest.approx(a.t, abs=1e-3)
            assert t["t_end"][r] == pytest.approx(b.t, abs=1e-3)
            for end, w in (("start", a), ("end", b)):
                assert t[f"{end}_north"][r] == pytest.approx(w.north, abs=1e-3)
                assert t[f"{end}_east"][r] == pytest.approx(w.east, abs=1e-3)
                assert t[f"{end}_depth"][r] == pytest.approx(w.depth, abs=1e-3)
                assert t[f"{end}_lat"][r] == pytest.approx(w.lat, abs=1e-9)
                assert t[f"{end}_lon"][r] == pytest.approx(w.lon, abs=1e-9)


def test_duration_is_path_over_speed(table):
    """The plan flies straight at constant speed between waypoints: the rows must say the same."""
    _, _, t = table
    assert np.allclose(t["duration_s"], t["t_end"] - t["t_start"], atol=2e-3)
    moving = t["speed_mps"] > 0
    np.testing.assert_allclose(t["path_m"][moving] / t["speed_mps"][moving], t["duration_s"][moving],
                               atol=0.01)
    np.testing.assert_allclose(t["path_m"], np.hypot(t["length_m"], t["end_depth"] - t["start_depth"]),
                               atol=2e-3)
    np.testing.assert_allclose(t["length_m"], np.hypot(t["end_north"] - t["start_north"],
                                                       t["end_east"] - t["start_east"]), atol=2e-3)


def test_bhv_leg_names_the_moos_behaviour_that_flies_the_row(table):
    plan, d, t = table
    for v in plan.vehicles:
        text = (d / f"{v.name}.bhv").read_text()
        legs = {}
        for block in re.findall(r"Behavior = BHV_Waypoint\s*\{(.*?)\}", text, re.S):
            m = re.search(r"condition = LEG == (\d+)", block)
            if m:
                legs[int(m.group(1))] = (float(re.search(r"speed = ([\d.]+)", block).group(1)),
                                         re.search(r"points = (\S+)", block).group(1))
        for r in np.flatnonzero(t["vehicle"] == v.name):
            n = int(t["bhv_leg"][r])
            speed, pts = legs[n]
            assert speed == pytest.approx(t["speed_mps"][r], abs=1e-3)
            x, y = moos.moos_xy([t["end_lat"][r]], [t["end_lon"][r]], plan.origin)
            xy = [tuple(map(float, p.split(","))) for p in pts.split(":")]
            assert min(math.dist(p, (x[0], y[0])) for p in xy) < 0.01


def test_header_comment_gives_epoch_and_origin(table):
    plan, d, _ = table
    head = (d / "schedule.csv").read_text().splitlines()[:2]
    assert all(h.startswith("#") for h in head)
    assert "2026-12-14T18:00:00Z" in head[1] and f"{plan.origin.lat:.9f}" in head[1]
