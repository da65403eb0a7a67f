"""The mission protocol, ground side, against our simulated vehicle and fault-injecting ones."""

import functools
import threading
import time

import pytest

from fleetplan.mavlink.link import Link, LinkError
from fleetplan.mavlink.mission_items import differences, plan_mission
from fleetplan.mavlink.upload import download, load_mission
from fleetplan.mavlink.vehicle import MissionServer
from tests.mavlink_helpers import (AlteringServer, DyingLinkServer, LossyServer, free_udp_port,
                                   ground_link, sim_vehicle)
from tests.plan_fixtures import scaled_plan, synthetic_plan

FAST = dict(item_timeout_s=0.3, max_resends=3)


@pytest.fixture(scope="module")
def items():
    return plan_mission(synthetic_plan(), "auv1")


def test_upload_is_read_back_compared_and_reported_loaded():
    plan = scaled_plan(2, 8)                     # a long mission: hundreds of items
    items = plan_mission(plan, "auv1")
    assert len(items) > 100
    with sim_vehicle() as (dev, sub), ground_link(dev) as link:
        report = load_mission(link, items)
        assert report.verified and report.attempts == 1
        assert differences(items, sub.server.items, ignore_home=False) == []


def test_no_heartbeat_within_the_timeout_is_a_clear_error():
    dev = f"udpout:127.0.0.1:{free_udp_port()}"
    link = Link.open(dev)
    t0 = time.monotonic()
    with pytest.raises(LinkError, match="no vehicle heartbeat .* within 1 s") as info:
        link.wait_vehicle(1.0)
    link.close()
    assert info.value.reason == "no_heartbeat" and time.monotonic() - t0 < 2.0


def test_a_rejected_mission_reports_the_vehicles_reason_and_is_not_retried(items):
    factory = functools.partial(MissionServer, capacity=len(items) - 1)
    with sim_vehicle(server_factory=factory) as (dev, sub), ground_link(dev) as link:
        with pytest.raises(LinkError, match="MAV_MISSION_NO_SPACE") as info:
            load_mission(link, items, **FAST)
        assert "after 1 attempt" in str(info.value) and "partial mission cleared" in str(info.value)
        assert sub.server.items == []


def test_items_lost_in_transit_are_requested_again_and_the_mission_loads(items):
    lose = {2, 5, len(items) - 1}
    servers = []

    def factory(send, **kw):
        servers.append(LossyServer(send, lose=lose, request_timeout_s=0.2, **kw))
        return servers[-1]

    with sim_vehicle(server_factory=factory) as (dev, sub), ground_link(dev) as link:
        report = load_mission(link, items, **FAST)
    assert report.verified
    assert report.upload.rerequested >= len(lose)
    assert all(servers[0].arrivals.count(seq) >= 2 for seq in lose)


def test_a_vehicle_asking_with_legacy_mission_request_gets_mission_item(items):
    factory = functools.partial(MissionServer, legacy_requests=True)
    with sim_vehicle(server_factory=factory) as (dev, sub), ground_link(dev) as link:
        report = load_mission(link, items, **FAST)
        held = list(sub.server.items)
    assert report.verified and report.upload.legacy
    assert any("float32" in n for n in report.notes)
    # float32 degrees: within 0.6 m at this longitude, and depths exact
    assert max(abs(a.y - b.y) for a, b in zip(items, held)) * 1e-7 * 75e3 < 0.6
    assert [a.z for a in items] == [b.z for b in held]


def test_a_link_that_dies_mid_upload_leaves_the_partial_mission_cleared(items):
    silent = threading.Event()
    factory = functools.partial(DyingLinkServer, die_after=4, silent=silent, dead_s=2.0)
    with sim_vehicle(server_factory=factory, silent=silent) as (dev, sub), ground_link(dev) as link:
        with pytest.raises(LinkError, match="link lost during upload") as info:
            load_mission(link, items, attempts=1, item_timeout_s=0.4, max_resends=3)
        # the link came back in time for MISSION_CLEAR_ALL: nothing of the new mission is left
        assert "partial mission cleared" in str(info.value)
        assert sub.server.items == []
        assert sub.state.mode != 3 and not sub.state.armed     # never switched to AUTO


def test_a_link_dead_for_good_is_reported_with_the_mission_not_cleared(items):
    silent = threading.Event()
    factory = functools.partial(DyingLinkServer, die_after=3, silent=silent, dead_s=None)
    with sim_vehicle(server_factory=factory, silent=silent) as (dev, sub), ground_link(dev) as link:
        with pytest.raises(LinkError, match="could NOT clear the partial mission") as info:
            load_mission(link, items, attempts=1, item_timeout_s=0.3, max_resends=2)
        assert info.value.reason == "timeout"
        assert 0 < len(sub.server.items) < len(items)     # what an ArduPilot would hold


def test_a_mission_read_back_different_from_the_one_sent_is_not_reported_loaded(items):
    with sim_vehicle(server_factory=AlteringServer) as (dev, sub), ground_link(dev) as link:
        with pytest.raises(LinkError, match="differs from the one sent") as info:
            load_mission(link, items, **FAST)
        assert "after 2 attempt" in str(info.value)
        assert sub.server.items == []


def test_download_returns_what_the_vehicle_holds(items):
    with sim_vehicle() as (dev, sub), ground_link(dev) as link:
        load_mission(link, items, verify=False)
        assert differences(items, download(link), ignore_home=False) == []


def test_a_lost_final_ack_is_settled_by_reading_the_mission_back(items):
    from tests.mavlink_helpers import AckLosingServer
    with sim_vehicle(server_factory=AckLosingServer) as (dev, sub), ground_link(dev) as link:
        report = load_mission(link, items, item_timeout_s=0.2, max_resends=2)
    assert report.verified and report.attempts == 1
    assert any("MISSION_ACK never came" in n for n in report.notes)
