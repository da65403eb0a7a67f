"""Re-timing reaches MAVLink vehicles in the mixed Zenoh dry run as it reaches native agents:
the ship 60 s late at pass 2, the dispatcher re-times, each bridge re-plans, uploads the new
mission over its link (UDP for auv2, TCP for auv3) and resumes it; the simulator holds its
clock while the uploads run, so they land at the sim time the command was sent."""

import pytest

from fleetplan.fleet.zenoh_dryrun import zenoh_dry_run
from tests.fleet_fixtures import plan_small

pytestmark = pytest.mark.slow
MAVLINK = {"auv2": "udp", "auv3": "tcp"}


def test_mavlink_vehicles_take_the_retimed_mission_over_their_link_and_keep_covering(tmp_path):
    plan_dir = plan_small(tmp_path)
    summary = zenoh_dry_run(plan_dir, tmp_path / "run", fleet="mlate", mavlink=MAVLINK,
                            faults=["ship-late:60@2"], picture=False, timeout_s=150)
    assert any(r["pass"] == 2 for r in summary["retimed"])
    for name in MAVLINK:
        rec = summary["mavlink"][name]
        assert rec["uploads"] >= 2                     # the first mission, then re-timed ones
        log = (tmp_path / "run" / "logs" / f"{name}.log").read_text()
        assert "re-timed: pass 2" in log and "not loaded" not in log
        assert summary["vehicles"][name]["coverage"] >= 0.95, name
    assert summary["missions_complete"] == summary["vehicles_total"]
    assert "no UPDATE outcome" not in (tmp_path / "run" / "logs" / "sim.log").read_text()
