"""The dry run's lockstep on the wire: one steps sample per tick, each agent reads its own part."""

import json
import threading
import time

import pytest
import zenoh

from fleetplan.bus import keys, messages
from fleetplan.bus.session import open_session
from fleetplan.fleet.lockstep import decode_act, decode_step, encode_steps
from tests.fleet_fixtures import free_endpoint


def _step(name, t, n_readings):
    return {"schema": "fleetplan.step/1", "vehicle": name, "t": t,
            "readings": [["imu", {"t": t, "yaw_rate": 0.01 * k, "note": 'quote " and \\ and "steps":{'}]
                         for k in range(n_readings)],
            "inbox": [{"kind": "cmd", "payload": '{"steps":{"auv1":1}}', "key": "k"}],
            "want_report": False, "link": True, "die": False}


def test_each_vehicle_reads_exactly_its_own_step_and_the_whole_is_plain_json():
    steps = {f"auv{i}": _step(f"auv{i}", 12.5, i) for i in range(1, 8)}
    payload = encode_steps(12.5, 50, steps)
    whole = messages.validate(json.loads(payload), expect="fleetplan.steps/1")   # any reader
    assert whole["steps"] == steps and whole["tick"] == 50
    for name, step in steps.items():
        assert decode_step(payload, name) == (50, step)
    assert decode_step(payload, "auv9") == (50, None)            # a tick not for this vehicle


def test_a_garbled_steps_sample_is_a_bad_message():
    payload = encode_steps(1.0, 3, {"auv1": _step("auv1", 1.0, 2)})
    for bad in (b"not json", payload[:40], payload.replace(b'"tick":3', b'"tick":"3"'),
                payload.replace(b'"auv1":[', b'"auv1":[7,')):
        with pytest.raises(messages.BadMessage):
            decode_step(bad, "auv1")


def test_an_answer_without_its_tick_is_refused():
    act = {"schema": "fleetplan.act/1", "vehicle": "auv1", "t": 1.0, "rpm": 1.0, "rudder_rad": 0.0,
           "elevator_rad": 0.0, "done": False}
    assert decode_act(json.dumps(dict(act, tick=4)).encode())["tick"] == 4
    with pytest.raises(messages.BadMessage, match="tick"):
        decode_act(json.dumps(act).encode())


def test_one_sample_out_gets_every_agents_answer_back_through_a_router():
    """Seven client sessions answer a router's steps samples: every tick, every answer, no loss."""
    ep = free_endpoint()
    router = open_session(mode="router", listen=[ep])
    names = [f"auv{i}" for i in range(1, 8)]
    clients, decl = [], []
    for n in names:
        c = open_session(mode="client", connect=[ep])
        pub = c.declare_publisher(keys.sim("lk", n, "act"), express=True,
                                  congestion_control=zenoh.CongestionControl.BLOCK)

        def on_steps(sample, n=n, pub=pub):
            tick, step = decode_step(sample.payload.to_bytes(), n)
            pub.put(json.dumps({"schema": "fleetplan.act/1", "vehicle": n, "t": step["t"], "rpm": step["t"],
                                "rudder_rad": 0.0, "elevator_rad": 0.0, "done": False, "tick": tick}).encode())
        decl += [c.declare_subscriber(keys.sim_steps("lk"), on_steps), pub]
        clients.append(c)
    got: dict[int, dict] = {}
    cv = threading.Condition()

    def on_act(sample):
        r = decode_act(sample.payload.to_bytes())
        with cv:
            got.setdefault(r["tick"], {})[r["vehicle"]] = r["rpm"]
            cv.notify_all()
    sub = router.declare_subscriber(f"{keys.PREFIX}/lk/sim/*/act", on_act)
    steps_pub = router.declare_publisher(keys.sim_steps("lk"), express=True,
                                         congestion_control=zenoh.CongestionControl.BLOCK)
    try:
        time.sleep(0.5)
        for tick in range(1, 101):
            steps_pub.put(encode_steps(tick * 0.25, tick, {n: _step(n, tick * 0.25, 20) for n in names}))
            with cv:
                assert cv.wait_for(lambda: len(got.get(tick, {})) == len(names), timeout=10.0)
        assert all(got[k] == {n: k * 0.25 for n in names} for k in range(1, 101))
    finally:
        sub.undeclare()
        for c in clients:
            c.close()
        router.close()


def test_zenoh_dry_run_flies_exactly_the_in_process_run(tmp_path, monkeypatch):
    """Lockstep over Zenoh changes nothing the vehicles do: the first 120 s of the mission, bit
    for bit, as the in-process dry run flies them (formation keeping off: it exists only where
    the vehicles hear each other over the fleet's link, which the in-process run does not model)."""
    import numpy as np

    from fleetplan.dryrun import dry_run
    from fleetplan.fleet.zenoh_dryrun import zenoh_dry_run
    from fleetplan.plan import read_plan
    from tests.fleet_fixtures import plan_small

    monkeypatch.setenv("FLEETPLAN_FORMATION", "off")
    plan_dir = plan_small(tmp_path)
    zenoh_dry_run(plan_dir, tmp_path / "run", endpoint=free_endpoint(), fleet="same", picture=False,
                  timeout_s=120, t_stop=120.0)
    ref = dry_run(read_plan(plan_dir), seed=0, t_stop=120.0)
    for name, agent in ref.agents.items():
        lines = [x for x in (tmp_path / "run" / "vehicles" / name / "nav.csv").read_text().splitlines()
                 if not x.startswith("#")]
        cols = lines[0].split(",")
        got = np.array([[float(v) for v in x.split(",")] for x in lines[1:]])
        want = agent.nav_table()
        assert len(got) == len(want["t"]) > 100
        for k in ("t", "north_m", "east_m", "depth_m", "heading_deg"):
            assert np.allclose(got[:, cols.index(k)], want[k], rtol=0, atol=1e-6), (name, k)
