"""MAVSDK's MissionRawServer (a vehicle-side mission server nobody here wrote) receives our upload."""

import threading

import pytest

from fleetplan.mavlink.mission_items import WireItem, differences, f32, plan_mission
from fleetplan.mavlink.upload import download, upload
from tests.mavlink_helpers import free_udp_port, ground_link
from tests.plan_fixtures import synthetic_plan

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.component_type import ComponentType  # noqa: E402
from mavsdk.mavsdk import Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw_server.mission_raw_server import (MissionRawServer,  # noqa: E402
                                                                  MissionRawServerResult)


def test_mavsdk_mission_raw_server_receives_the_plan_item_for_item():
    items = plan_mission(synthetic_plan(), "auv2")
    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        server = MissionRawServer(sdk.server_component())
        got, arrived = [], threading.Event()

        def on_mission(result, plan, _user):
            got.append((result, plan))
            arrived.set()

        server.subscribe_incoming_mission(on_mission)
        with ground_link(f"udpout:127.0.0.1:{port}", timeout_s=8.0) as link:
            stats = upload(link, items)
            assert arrived.wait(5.0)
            held = download(link)          # and MAVSDK serves it back
        result, plan = got[0]
        # MAVSDK's items are MISSION_ITEM_INT's fields: x, y the int32 sent
        received = [WireItem(m.seq, m.frame, m.command, m.current, m.autocontinue,
                             tuple(f32(p) for p in (m.param1, m.param2, m.param3, m.param4)),
                             m.x, m.y, f32(m.z)) for m in plan.mission_items]
    finally:
        sdk.destroy()
    assert result == MissionRawServerResult.SUCCESS and not stats.legacy
    assert differences(items, received, ignore_home=False) == []
    assert differences(items, held, ignore_home=False) == []
