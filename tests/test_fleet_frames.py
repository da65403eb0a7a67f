"""Compact command frames for the acoustic link, and fault specs."""

import json

import pytest

from fleetplan.bus import messages
from fleetplan.bus.auth import Rejected, Signer
from fleetplan.errors import UserError
from fleetplan.fleet import compact
from fleetplan.fleet.faults import parse_fault

KEY = bytes(range(32))
SLOT_BYTES = 32          # sim_stub's modem: bytes per TDMA slot (missions/sim/default.toml)


def test_abort_and_retime_frames_fit_one_acoustic_slot_while_signed_json_does_not():
    abort = compact.encode(KEY, "alpha", "dispatcher", 7, 1234.5, "ABORT")
    retime = compact.encode(KEY, "alpha", "dispatcher", 8, 1234.5, "RETIME", pass_index=2, delta_s=60.0)
    signed = Signer(KEY, "alpha", "dispatcher").sign(messages.command("ABORT"), t=1234.5)
    assert len(abort) <= SLOT_BYTES and len(retime) <= SLOT_BYTES
    assert len(signed) > 4 * SLOT_BYTES


def test_retime_frame_round_trips_its_arguments():
    frame = compact.encode(KEY, "alpha", "dispatcher", 3, 1500.04, "RETIME", target=1, pass_index=2, delta_s=-12.5)
    got = compact.decode(frame, KEY, "alpha", "dispatcher", now=1505.0, last_seq={})
    assert got["command"] == "RETIME" and got["pass_index"] == 2 and got["delta_s"] == -12.5
    assert got["target"] == 1 and got["t"] == pytest.approx(1500.0)


def test_tampered_frame_is_rejected():
    frame = bytearray(compact.encode(KEY, "alpha", "dispatcher", 3, 10.0, "HOLD"))
    frame[1] = compact.COMMANDS["ABORT"]
    with pytest.raises(Rejected, match="bad mac"):
        compact.decode(bytes(frame), KEY, "alpha", "dispatcher", now=10.0, last_seq={})


def test_frame_of_another_fleet_or_sender_is_rejected():
    frame = compact.encode(KEY, "bravo", "dispatcher", 3, 10.0, "ABORT")
    with pytest.raises(Rejected, match="bad mac"):
        compact.decode(frame, KEY, "alpha", "dispatcher", now=10.0, last_seq={})
    frame = compact.encode(KEY, "alpha", "auv3", 3, 10.0, "ABORT")
    with pytest.raises(Rejected, match="bad mac"):
        compact.decode(frame, KEY, "alpha", "dispatcher", now=10.0, last_seq={})


def test_replayed_and_stale_frames_are_rejected():
    seen: dict = {}
    frame = compact.encode(KEY, "alpha", "dispatcher", 3, 10.0, "ABORT")
    compact.decode(frame, KEY, "alpha", "dispatcher", now=11.0, last_seq=seen)
    with pytest.raises(Rejected, match="replayed"):
        compact.decode(frame, KEY, "alpha", "dispatcher", now=12.0, last_seq=seen)
    old = compact.encode(KEY, "alpha", "dispatcher", 9, 10.0, "ABORT")
    with pytest.raises(Rejected, match="stale"):
        compact.decode(old, KEY, "alpha", "dispatcher", now=100.0, last_seq=seen)


def test_fault_specs_parse_and_bad_ones_name_the_syntax():
    assert parse_fault("lose:auv2@600").t_s == 600.0
    m = parse_fault("mute:auv3@100+45")
    assert (m.vehicle, m.t_s, m.duration_s) == ("auv3", 100.0, 45.0)
    late = parse_fault("ship-late:60@2")
    assert (late.late_s, late.pass_index) == (60.0, 2)
    with pytest.raises(UserError, match="lose:NAME@T"):
        parse_fault("lose:auv2")


def test_signed_command_carries_its_compact_form_readably():
    frame = compact.encode(KEY, "alpha", "dispatcher", 1, 0.0, "ABORT")
    msg = dict(messages.command("ABORT"), acoustic=frame.hex())
    doc = json.loads(Signer(KEY, "alpha", "dispatcher").sign(msg, t=0.0))
    assert bytes.fromhex(doc["acoustic"]) == frame and doc["command"] == "ABORT"


def test_formation_trim_slows_the_vehicle_ahead_and_ignores_stale_or_distant_neighbours():
    from fleetplan.fleet.collab import Report, lane_speed_update, speed_trim

    own = Report("auv2", 100.0, 10.0, 3.0, 0.0, 1.5)            # 10 m ahead on a northbound lane
    left = Report("auv1", 100.0, 0.0, 0.0, 0.0, 1.5)
    right = Report("auv3", 100.0, 0.0, 6.0, 0.0, 1.5)
    assert speed_trim(own, [left, right], 0.0, 100.0) < 0.0
    behind = Report("auv2", 100.0, -10.0, 3.0, 0.0, 1.5)
    assert speed_trim(behind, [left, right], 0.0, 100.0) > 0.0
    stale = Report("auv1", 50.0, 0.0, 0.0, 0.0, 1.5)
    far = Report("auv9", 100.0, 0.0, 300.0, 0.0, 1.5)
    assert speed_trim(own, [stale, far], 0.0, 100.0) == 0.0
    assert lane_speed_update(1.5, -0.9, 0.8, 2.0) == "speed=0.800"


def test_lane_trim_eases_the_vehicle_ahead_even_when_its_gate_timing_is_pinned_at_the_top_speed():
    from fleetplan.fleet.collab import lane_demand_mps, lane_restore_update, lane_trim_update

    # 40 m to the gate with 10 s left: the LaneRun alone asks for 4 m/s, above its 2 m/s limit
    demand = lane_demand_mps(-40.0, 110.0, 100.0, 1.5)
    assert demand == 4.0
    assert lane_trim_update(demand, 0.8, 2.0, -0.2) == "speed=1.800 # speed_min=1.800 # speed_max=1.800"
    # past the gate the nominal speed is the base; the trim never leaves the lane's limits
    assert lane_demand_mps(5.0, 110.0, 120.0, 1.5) == 1.5
    assert lane_trim_update(1.5, 0.8, 2.0, 0.2) == "speed=1.700 # speed_min=1.700 # speed_max=1.700"
    assert lane_trim_update(0.5, 0.8, 2.0, -0.2) == "speed=0.800 # speed_min=0.800 # speed_max=0.800"
    assert lane_restore_update(1.5, 0.8, 2.0) == "speed=1.500 # speed_min=0.800 # speed_max=2.000"


def test_hold_parameters_keep_the_present_position_and_depth_and_orbit_under_way():
    from fleetplan.fleet.hold import DEPTH, STATION, hold_behaviours, hold_params

    ps = hold_params(12.5, -3.25, 7.3, orbit_radius_m=16.0, speed_mps=0.8)
    assert ps[STATION]["station_pt"] == "12.50,-3.25" and ps[DEPTH]["depth"] == "7.30"
    assert float(ps[STATION]["min_speed"]) > 0.0           # a torpedo vehicle cannot hover
    assert hold_params(None, None, 2.0, orbit_radius_m=16.0, speed_mps=0.8)[STATION]["station_pt"] == \
        "present_position"
    station, depth = hold_behaviours(ps)
    assert station.station == (12.5, -3.25) and depth.kind == "BHV_ConstantDepth"
    assert [str(c) for c in station.conditions] == [str(c) for c in depth.conditions]


def test_retime_of_command_reads_both_command_forms_and_ignores_others():
    from fleetplan.fleet.retiming import retime_of_command

    new = messages.command("UPDATE", "auv1", {"leg005_lane_p1": "gate_time=443.00"},
                           retime={"pass": 1, "delta_s": 4.0, "t_now": 346.9, "ship_late_s": 4.04})
    old = messages.command("UPDATE", "*", {"retime": {"pass": 2, "delta_s": -3.0, "t_now": 10.0}})
    assert retime_of_command(json.dumps(new)) == {"t": 346.9, "pass": 1, "delta_s": 4.0, "ship_late_s": 4.04}
    assert retime_of_command(json.dumps(old)) == {"t": 10.0, "pass": 2, "delta_s": -3.0}
    assert retime_of_command(json.dumps(messages.command("ABORT"))) is None
    assert retime_of_command(b"\xff not json") is None
