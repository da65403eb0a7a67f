"""The dry run on two cores: agents stepped in a second process, in lockstep with the world,
fly exactly as they do in one process (same readings, messages and clock, in the same order)."""

import numpy as np

from fleetplan.dryrun import default_workers, dry_run
from tests.dryrun_fixtures import short_plan


def _tables(result):
    return {n: (a.nav_table(), a.helm_table(), a.events, a.done, dict(a.filter.stats))
            for n, a in result.agents.items()}


def test_agents_in_a_second_process_fly_exactly_as_in_one():
    plan = short_plan(4)
    one = dry_run(plan, seed=3, workers=1)
    two = dry_run(plan, seed=3, workers=2)
    assert two.profile["agent_workers"] == 2 and len(two.profile["remote_agents"]) == 2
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
    for name in one.world.names:
        t1, t2 = one.world.stream(name, "truth"), two.world.stream(name, "truth")
        assert np.array_equal(t1["north_m"], t2["north_m"]) and np.array_equal(t1["east_m"], t2["east_m"])


def test_agents_returned_from_the_second_process_drive_their_vehicles_again():
    plan = short_plan(4)
    two = dry_run(plan, seed=1, workers=2)
    for name, agent in two.agents.items():
        assert agent.driver is not None and agent.driver.name == name
        assert agent.clock.now() == two.world.t


def test_one_process_is_the_default_and_two_are_asked_for():
    assert default_workers(1) == 1 and default_workers(7) == 1
    assert dry_run(short_plan(3), seed=0, t_stop=20.0).profile["agent_workers"] == 1
