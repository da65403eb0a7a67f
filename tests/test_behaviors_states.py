"""Run states and flags as pHelmIvP posts them (idle / running / active / completed)."""

from behaviors.behavior import Behavior
from behaviors.helm import Helm
from behaviors.heading_speed import ConstantSpeed
from behaviors.objective import Domain, Objective
from behaviors.timer import Timer


class Toggle(Behavior):
    """Produces an objective only while PRODUCE = yes (to see active/inactive transitions)."""
    kind = "BHV_TestToggle"

    def on_run_state(self):
        if self.bb.text("PRODUCE") == "yes":
            import numpy as np
            return Objective(pwt=self.pwt, speed=np.zeros(len(self.domain.speed_mps)))
        return None


SPEED_ONLY = Domain(optional=frozenset({"heading", "depth"}))
FLAGS = dict(idleflag="F_IDLE = 1", inactiveflag="F_INACTIVE = 1", runflag="F_RUN = 1",
             runxflag="F_RUNX = 1", activeflag="F_ACTIVE = 1", endflag="F_END = 1")


def posted(decision):
    return [v for v, _ in decision.posts if v.startswith("F_")]


def make(**kw):
    b = Toggle(name="t", condition="GO = true", **FLAGS, **kw)
    helm = Helm([b])
    helm.bb.set_nav(0, 0, 0, 0)
    return helm, b


def test_first_iteration_idle_posts_idle_and_inactive_flags():
    helm, _ = make()
    d = helm.step(0.0)
    assert d.states["t"] == "idle"
    assert sorted(posted(d)) == ["F_IDLE", "F_INACTIVE"]
    assert posted(helm.step(1.0)) == []          # staying idle posts nothing


def test_idle_to_running_posts_runflag_once_and_runxflag_every_iteration():
    helm, _ = make()
    helm.step(0.0)
    helm.post("GO", "true")
    d1, d2 = helm.step(1.0), helm.step(2.0)
    assert d1.states["t"] == "running"
    assert sorted(posted(d1)) == ["F_RUN", "F_RUNX"]
    assert posted(d2) == ["F_RUNX"]


def test_activeflag_when_an_objective_starts_and_inactiveflag_when_it_stops():
    helm, _ = make()
    helm.post("GO", "true")
    helm.step(0.0)
    helm.post("PRODUCE", "yes")
    d = helm.step(1.0)
    assert d.states["t"] == "active" and "F_ACTIVE" in posted(d)
    assert "F_ACTIVE" not in posted(helm.step(2.0))
    helm.post("PRODUCE", "no")
    d = helm.step(3.0)
    assert d.states["t"] == "running" and "F_INACTIVE" in posted(d)


def test_running_to_idle_posts_idle_and_inactive_flags():
    helm, _ = make()
    helm.post("GO", "true")
    helm.step(0.0)
    helm.post("GO", "false")
    d = helm.step(1.0)
    assert d.states["t"] == "idle"
    assert sorted(posted(d)) == ["F_IDLE", "F_INACTIVE"]


def test_duration_expiry_completes_posts_endflag_and_leaves_the_helm():
    helm, _ = make(duration=5)
    helm.post("GO", "true")
    for t in range(5):
        assert "F_END" not in posted(helm.step(float(t)))
    d = helm.step(5.0)
    assert d.states["t"] == "completed" and "F_END" in posted(d)
    assert helm.bb.get("F_END") == 1.0
    assert helm.behaviors == []


def test_perpetual_behaviour_posts_endflag_and_keeps_running():
    helm, b = make(duration=3, perpetual=True)
    helm.post("GO", "true")
    ends = []
    for t in range(10):
        d = helm.step(float(t))
        ends += [t for v in posted(d) if v == "F_END"]
    assert ends == [3, 6, 9]
    assert b in helm.behaviors and b.state == "running"


def test_duration_idle_decay_true_counts_idle_time_against_the_duration():
    helm, _ = make(duration=10)
    helm.post("GO", "true")
    helm.step(0.0)
    helm.post("GO", "false")
    helm.step(6.0)            # idle from 0 to 6 s
    helm.post("GO", "true")
    d = helm.step(10.0)
    assert d.states["t"] == "completed"


def test_duration_idle_decay_false_pauses_the_clock_while_idle():
    helm, _ = make(duration=10, duration_idle_decay=False)
    helm.post("GO", "true")
    helm.step(0.0)
    helm.post("GO", "false")
    for t in (2.0, 4.0, 6.0):
        helm.step(t)          # 6 s idle do not count
    helm.post("GO", "true")
    assert helm.step(10.0).states["t"] == "running"
    assert helm.step(15.0).states["t"] == "running"
    assert helm.step(16.1).states["t"] == "completed"


def test_duration_reset_restarts_the_clock():
    b = Timer(name="tm", duration=10, duration_reset="RESET = true", endflag="DONE = 1")
    helm = Helm([b])
    helm.step(0.0)
    helm.step(8.0)
    helm.post("RESET", "true")
    helm.step(9.0)
    assert helm.step(17.0).states["tm"] == "running"
    assert helm.step(19.5).states["tm"] == "completed"


def test_updates_change_parameters_mid_run():
    b = ConstantSpeed(name="spd", speed=1.0, duration="no-time-limit", updates="SPD_UPDATE")
    helm = Helm([b], domain=SPEED_ONLY)
    helm.bb.set_nav(0, 0, 0, 0)
    assert abs(helm.step(0.0).speed_mps - 1.0) < 1e-9
    helm.post("SPD_UPDATE", "speed=2.2 # basewidth=0.5")
    d = helm.step(1.0)
    assert abs(d.speed_mps - 2.2) < 1e-9 and b.basewidth == 0.5


def test_update_for_another_behaviour_name_is_ignored_and_bad_params_warn():
    # as IvPBehavior::checkUpdates: the good parameters of a faulty update still apply
    b = ConstantSpeed(name="spd", speed=1.0, duration="no-time-limit", updates="SPD_UPDATE")
    helm = Helm([b], domain=SPEED_ONLY)
    helm.bb.set_nav(0, 0, 0, 0)
    helm.post("SPD_UPDATE", "name=other # speed=2.0")
    assert abs(helm.step(0.0).speed_mps - 1.0) < 1e-9
    helm.post("SPD_UPDATE", "speed=2.0 # no_such_param=3")
    d = helm.step(1.0)
    assert abs(d.speed_mps - 2.0) < 1e-9
    assert any(v == "BHV_WARNING" and "no_such_param" in str(val) for v, val in d.posts)


def test_constant_speed_default_duration_is_zero_as_in_moos():
    helm = Helm([ConstantSpeed(name="spd", speed=1.0)])
    assert helm.step(0.0).states["spd"] == "completed"


def test_flag_macros_expand_ownship_position():
    b = Toggle(name="t", runflag="WHERE = $[OSX],$[OSY]")
    helm = Helm([b])
    helm.bb.set_nav(12.0, -3.5, 0, 0)
    helm.step(0.0)
    assert helm.bb.get("WHERE") == "12,-3.5"


def test_conditional_flag_posts_only_when_its_condition_holds():
    b = Toggle(name="t", runxflag="LOW_BATT_RTB = true [if] BATT < 20")
    helm = Helm([b])
    helm.bb.set_nav(0, 0, 0, 0)
    helm.post("BATT", 50.0)
    helm.step(0.0)
    assert not helm.bb.has("LOW_BATT_RTB")
    helm.post("BATT", 15.0)
    helm.step(1.0)
    assert helm.bb.get("LOW_BATT_RTB") == "true"
