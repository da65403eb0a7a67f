"""The dry run on two cores: agents stepped in a second process, in lockstep with the world,
fly exactly as they do in one process (same readings, messages and clock, in the same order)."""

import multiprocessing

import numpy as np
import pytest

from fleetplan.agent import pool as pool_module
from fleetplan.agent.pool import AgentPool
from fleetplan.clock import SimClock
from fleetplan import dryrun as dryrun_module
from fleetplan.dryrun import WORKERS_ENV, default_workers, dry_run, remote_agents
from fleetplan.errors import UserError
from fleetplan.vehicle_io import Actuators
from tests.dryrun_fixtures import short_plan


def _tables(result):
    return {n: (a.nav_table(), a.helm_table(), a.events, a.done, dict(a.filter.stats))
            for n, a in result.agents.items()}


def test_agents_in_a_second_process_fly_exactly_as_in_one():
    plan = short_plan(7)
    one = dry_run(plan, seed=3, workers=1)
    two = dry_run(plan, seed=3, workers=2)
    # 6 in the second process, 1 beside the world's step in the first: both kinds compared
    assert two.profile["agent_workers"] == 2 and len(two.profile["remote_agents"]) == 6
    assert list(two.agents) == list(one.agents)
    a, b = _tables(one), _tables(two)
    for name in a:
        nav1, helm1, ev1, done1, stats1 = a[name]
        nav2, helm2, ev2, done2, stats2 = b[name]
        assert len(nav1["t"]) > 100
        for col in nav1:
            assert np.array_equal(nav1[col], nav2[col], equal_nan=True), (name, col)
        for col in helm1:
            assert np.array_equal(helm1[col], helm2[col], equal_nan=True), (name, col)
        assert (ev1, done1, stats1) == (ev2, done2, stats2)
    assert one.messages == two.messages
    # the vehicles start at the surface, where a report goes by radio within a tick: those ticks
    # were handed over waiting for the last tick's reports (the child a tick ahead otherwise)
    assert two.profile["worker"]["ticks_waiting_for_reports"] > 0
    for name in one.world.names:
        t1, t2 = one.world.stream(name, "truth"), two.world.stream(name, "truth")
        assert np.array_equal(t1["north_m"], t2["north_m"]) and np.array_equal(t1["east_m"], t2["east_m"])


def test_agents_returned_from_the_second_process_drive_their_vehicles_again():
    plan = short_plan(4)
    two = dry_run(plan, seed=1, workers=2)
    for name, agent in two.agents.items():
        assert agent.driver is not None and agent.driver.name == name
        assert agent.clock.now() == two.world.t


def test_two_processes_are_the_default_on_two_cores_unless_the_machine_is_overloaded(monkeypatch):
    monkeypatch.delenv(WORKERS_ENV, raising=False)
    monkeypatch.setattr(dryrun_module, "_cores_and_load", lambda: (2, 4.5))
    assert default_workers(7) == 1
    assert dry_run(short_plan(3), seed=0, t_stop=20.0).profile["agent_workers"] == 1
    monkeypatch.setattr(dryrun_module, "_cores_and_load", lambda: (1, 0.0))
    assert default_workers(7) == 1
    monkeypatch.setattr(dryrun_module, "_cores_and_load", lambda: (2, 1.2))
    assert default_workers(7) == 2 and default_workers(1) == 1


def test_the_environment_chooses_the_processes_and_rejects_a_non_number(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")
    assert default_workers(7) == 2
    monkeypatch.setenv(WORKERS_ENV, "two")
    with pytest.raises(UserError, match=WORKERS_ENV):
        default_workers(7)


def test_the_second_process_takes_the_later_agents_so_the_first_has_the_worlds_step_beside_the_rest():
    names = [f"auv{k}" for k in range(1, 8)]
    assert remote_agents(names, 2) == names[1:]          # the first's round weighs ~4 agents
    assert remote_agents(names[:5], 2) == names[:5]
    assert remote_agents(names, 1) == [] and remote_agents(names[:1], 2) == []


class _EchoAgent:
    """Commands what it read (rows of one column block) and reports its clock; fails on request."""

    def __init__(self, name, fail_at=None):
        self.name, self.fail_at, self.done = name, fail_at, False
        self.clock, self.driver, self.got = SimClock(0.0), _Driver(name), []

    def receive(self, reading):
        self.got.append(reading)

    def step(self):
        now = self.clock.now()
        if self.fail_at is not None and now >= self.fail_at:
            raise ValueError(f"{self.name} failed at {now}")
        rows = self.driver.read()
        self.driver.command(Actuators(float(len(rows)), now, float(len(self.got))))

    def report(self):
        return {"t": self.clock.now()}


class _Driver:
    def __init__(self, name):
        self.name = name

    def read(self):
        return []


def _block(n):
    return [("depth", ("t", "depth_m"), [[0.1 * k for k in range(n)], [4.0] * n])]


@pytest.mark.parametrize("start", ["fork, a buffer too small for some ticks", "spawn, the pipe only"])
def test_every_tick_crosses_unchanged_through_the_buffer_or_the_pipe(monkeypatch, start):
    monkeypatch.setattr(pool_module, "BUFFER_BYTES", 256)
    if start.startswith("spawn"):
        monkeypatch.setattr(pool_module, "_context", lambda: multiprocessing.get_context("spawn"))
    pool = AgentPool({"a": _EchoAgent("a"), "b": _EchoAgent("b")}, ["a", "b"])
    try:
        for tick, n in enumerate((2, 5000, 3)):
            pool.start_tick(0.25 * (tick + 1), [_block(n), _block(1)], [(1, ["hello"])], {0})
            (cmd_a, done_a, rep_a), (cmd_b, _, rep_b) = pool.finish_tick()
            assert cmd_a == [Actuators(float(n), 0.25 * (tick + 1), 0.0)] and not done_a
            assert cmd_b == [Actuators(1.0, 0.25 * (tick + 1), float(tick + 1))]
            assert rep_a == {"t": 0.25 * (tick + 1)} and rep_b is None
        back = pool.close()
    finally:
        pool.terminate()
    assert [len(back[n].got) for n in ("a", "b")] == [0, 3] and back["a"].driver is None


def test_an_agent_failing_in_the_second_process_raises_in_the_first_with_its_traceback():
    pool = AgentPool({"a": _EchoAgent("a", fail_at=0.5)}, ["a"])
    try:
        pool.start_tick(0.25, [_block(1)], None, set())
        pool.finish_tick()
        pool.start_tick(0.5, [_block(1)], None, set())
        with pytest.raises(RuntimeError, match="a failed at 0.5"):
            pool.finish_tick()
    finally:
        pool.terminate()


@pytest.mark.parametrize("start", ["fork, a buffer too small for some ticks", "spawn, the pipe only"])
def test_a_tick_handed_over_before_the_last_is_answered_is_answered_after_it(monkeypatch, start):
    monkeypatch.setattr(pool_module, "BUFFER_BYTES", 256)
    if start.startswith("spawn"):
        monkeypatch.setattr(pool_module, "_context", lambda: multiprocessing.get_context("spawn"))
    pool = AgentPool({"a": _EchoAgent("a")}, ["a"])
    try:
        pool.start_tick(0.25, [_block(3)], None, set())
        for tick, n in enumerate((5000, 2, 4000, 1), start=2):      # always one tick ahead
            pool.start_tick(0.25 * tick, [_block(n)], None, set())
            (cmd, _, _), = pool.finish_tick()
            assert cmd[0].rudder_rad == 0.25 * (tick - 1)
        (cmd, _, _), = pool.finish_tick()
        assert cmd == [Actuators(1.0, 0.25 * 5, 0.0)]
        pool.close()
    finally:
        pool.terminate()


def test_a_tick_that_waits_for_more_messages_delivers_them_after_the_first_and_then_steps():
    a = _EchoAgent("a")
    pool = AgentPool({"a": a}, ["a"])
    try:
        pool.start_tick(0.25, [_block(1)], [(0, ["first"])], set(), more=True)
        pool.add_inbox([(0, ["second", "third"])])
        (cmd, _, _), = pool.finish_tick()
        assert cmd == [Actuators(1.0, 0.25, 3.0)]         # all three messages in before the step
        back = pool.close()
    finally:
        pool.terminate()
    assert back["a"].got == ["first", "second", "third"]


def test_the_pool_refuses_a_third_tick_in_hand_more_messages_unasked_and_closing_early():
    pool = AgentPool({"a": _EchoAgent("a")}, ["a"])
    try:
        with pytest.raises(RuntimeError, match="add_inbox without"):
            pool.add_inbox([(0, ["x"])])
        pool.start_tick(0.25, [_block(1)], None, set())
        pool.start_tick(0.5, [_block(1)], None, set())
        with pytest.raises(RuntimeError, match="third tick"):
            pool.start_tick(0.75, [_block(1)], None, set())
        with pytest.raises(RuntimeError, match="still in hand"):
            pool.close()
        pool.finish_tick()
        pool.finish_tick()
        with pytest.raises(RuntimeError, match="without a tick"):
            pool.finish_tick()
        pool.close()
    finally:
        pool.terminate()


@pytest.mark.parametrize("workers", [1, 2])
def test_the_run_ends_one_tick_after_the_last_mission_is_complete(workers):
    # the second process is a tick ahead: the tick after the last completion is flown either way
    plan = short_plan(3)
    r = dry_run(plan, seed=0, workers=workers)
    tick = r.profile["tick_s"]
    completed = [t for a in r.agents.values() for t, what in a.events if what == "mission complete"]
    assert len(completed) == 3
    # that tick, the next, and the world's step past it (the world's steps carry a remainder)
    assert 2 * tick - r.world.dt <= r.t_end - max(completed) <= 2 * tick + r.world.dt
