"""The on-board filter in the loop on sim_stub's Bayview run (its dynamics and sensor models)."""

import pytest

pytest.importorskip("sim_stub.world")

from fleetplan.nav.onboard import run_onboard  # noqa: E402
from tests.navlog_synth import fly_sim, horizontal_error  # noqa: E402


def test_one_lap_in_the_simulator_with_ranges_every_30s_stays_within_a_metre():
    log, live_err, _, _ = fly_sim(seed=3, interval=30.0, laps=1)
    assert live_err.mean() < 1.0
    # replaying the simulator's log gives the agent's own figures (same filter, same data)
    replay = horizontal_error(run_onboard(log), log, 20.0).mean()
    assert replay == pytest.approx(live_err.mean(), abs=0.1)
