"""The agent against sim_stub: it flies a waypoint mission and a lane run under a moving ship."""

import math
from pathlib import Path

import numpy as np
import pytest

from fleetplan.dryrun import dry_run, fly_course
from fleetplan.nav.course import load_course
from fleetplan.run_summary import summarise
from tests.dryrun_fixtures import short_plan

BAYVIEW = Path(__file__).resolve().parents[1] / "missions" / "bayview" / "course.toml"


@pytest.fixture(scope="module")
def bayview_run():
    return fly_course(load_course(BAYVIEW), interval_s=2.0, seed=3, laps=1)


def test_agent_flies_the_waypoint_course_to_its_end(bayview_run):
    agent = bayview_run.agents["auv1"]
    assert agent.done
    course = load_course(BAYVIEW)
    end_n, end_e = course.waypoints()[-1]
    tru = bayview_run.world.stream("auv1", "truth")
    t_done = next(t for t, e in agent.events if e == "mission complete")
    k = int(np.searchsorted(tru["t"], t_done))
    # the waypoint behaviour completes within its capture radius (2 m) of the last point
    assert math.hypot(tru["north_m"][k] - end_n, tru["east_m"][k] - end_e) < 3.0


def test_agent_keeps_to_the_waypoint_track_and_its_depth(bayview_run):
    s = summarise(bayview_run)
    v = s["vehicles"]["auv1"]
    # the paper's vehicle averaged 1.95 m from its track (ranges every 30 s); corners included
    assert v["cross_track_m"]["mean"] < 1.0
    assert v["nav_error_m"]["mean"] < 0.5          # ranges every 2 s
    assert v["depth_error_m"]["max"] < 1.0          # +-1 m throughout the course legs


def test_agent_runs_its_lane_beneath_the_ship_and_covers_the_grid():
    result = dry_run(short_plan(1), seed=5)
    s = summarise(result)
    assert result.agents["auv1"].done
    assert s["coverage"] >= 0.95
    assert s["cross_track_m"]["mean"] < 0.5
    lane = s["vehicles"]["auv1"]["depth_error_m"]
    assert lane["max"] < 1.0
    # and it passed the gate near its planned time (LaneRun times the run-in)
    helm = result.agents["auv1"].helm
    assert abs(helm.bb.num("LANE_GATE_ERROR")) < 3.0


def test_the_controllers_lead_the_state_by_the_actuation_delay_and_keep_depth_tighter():
    # dry runs move the actuators one control period after the readings (World.latency_s);
    # acting on the state one period ahead keeps the depth loop's margin (eq. 1)
    from fleetplan.agent.agent import AgentConfig

    plan = short_plan(1)
    led = summarise(dry_run(plan, seed=5))["vehicles"]["auv1"]["depth_error_m"]["max"]
    lagging = summarise(dry_run(plan, seed=5, agent_config=AgentConfig(actuation_delay_s=0.0)))
    late = lagging["vehicles"]["auv1"]["depth_error_m"]["max"]
    print(f"depth error max: led {led:.3f} m, lagging {late:.3f} m")
    assert led < 0.25 and led < late
