"""IVPHELM_ALLSTOP: why the helm stops, and the one-iteration grace MOOS gives mode changes."""

from behaviors.heading_speed import ConstantHeading, ConstantSpeed
from behaviors.helm import Helm
from behaviors.objective import Domain


def test_nothing_to_do_keeps_the_last_desires_one_iteration_then_zeros_them():
    spd = ConstantSpeed(name="s", speed=1.5, duration="no-time-limit", condition="GO = true")
    hdg = ConstantHeading(name="h", heading=90, duration="no-time-limit", condition="GO = true")
    helm = Helm([spd, hdg])
    helm.bb.set_nav(0, 0, 0, 0)
    helm.post("GO", "true")
    d = helm.step(0.0)
    assert d.ok and d.speed_mps == 1.5 and d.heading_deg == 90.0
    helm.post("GO", "false")
    d1, d2 = helm.step(1.0), helm.step(2.0)
    assert d1.allstop == "NothingToDo" and d1.speed_mps == 1.5
    assert d2.allstop == "NothingToDo" and d2.speed_mps == 0.0
    assert helm.bb.get("IVPHELM_ALLSTOP") == "NothingToDo" and helm.bb.get("DESIRED_SPEED") == 0.0


def test_missing_heading_decision_is_an_allstop_unless_optional():
    spd = ConstantSpeed(name="s", speed=1.0, duration="no-time-limit")
    helm = Helm([spd])
    helm.bb.set_nav(0, 0, 0, 0)
    assert helm.step(0.0).allstop == "MissingDecVars:heading"
    helm2 = Helm([ConstantSpeed(name="s", speed=1.0, duration="no-time-limit")],
                 domain=Domain(optional=frozenset({"heading", "depth"})))
    assert helm2.step(0.0).ok


def test_allstop_clear_is_posted_once_decisions_resume():
    hdg = ConstantHeading(name="h", heading=45, duration="no-time-limit", condition="GO = true")
    spd = ConstantSpeed(name="s", speed=1.0, duration="no-time-limit", condition="GO = true")
    helm = Helm([hdg, spd])
    helm.bb.set_nav(0, 0, 0, 0)
    d = helm.step(0.0)
    assert ("IVPHELM_ALLSTOP", "NothingToDo") in d.posts
    helm.post("GO", "true")
    d = helm.step(1.0)
    assert ("IVPHELM_ALLSTOP", "clear") in d.posts
    assert ("IVPHELM_ALLSTOP", "clear") not in helm.step(2.0).posts   # only on change


def test_a_behaviour_that_fails_halts_the_helm_with_a_reason_instead_of_crashing():
    from behaviors.behavior import Behavior

    class Broken(Behavior):
        kind = "BHV_Broken"

        def on_run_state(self):
            raise ZeroDivisionError("bad day")

    hdg = ConstantHeading(name="h", heading=45, duration="no-time-limit")
    spd = ConstantSpeed(name="s", speed=1.0, duration="no-time-limit")
    helm = Helm([Broken(name="b"), hdg, spd])
    helm.bb.set_nav(0, 0, 0, 0)
    d = helm.step(0.0)
    assert d.allstop == "BehaviorError" and d.speed_mps == 0.0
    assert "bad day" in helm.bb.get("BHV_ERROR")


def test_nan_in_an_objective_is_dropped_and_halts_the_helm():
    import numpy as np

    from behaviors.behavior import Behavior
    from behaviors.objective import Objective

    class NaNSpeed(Behavior):
        kind = "BHV_NaNSpeed"

        def on_run_state(self):
            u = np.zeros(len(self.domain.speed_mps))
            u[3] = np.nan
            return Objective(pwt=self.pwt, speed=u)

    helm = Helm([NaNSpeed(name="n"), ConstantHeading(name="h", heading=10, duration="no-time-limit"),
                 ConstantSpeed(name="s", speed=1.0, duration="no-time-limit")])
    helm.bb.set_nav(0, 0, 0, 0)
    d = helm.step(0.0)
    assert d.allstop == "BehaviorError"
    assert d.errors == ("n: NaN detected in objective function",)


def test_initialize_posts_at_startup_so_later_posts_override_it():
    from behaviors.bhv import load_helm, parse_bhv
    text = ("initialize DEPLOY = false\ninitialize_ SPEED_SET = 1.0\n"
            "Behavior = BHV_ConstantSpeed\n{\n name = s\n condition = DEPLOY = true\n speed = 1.0\n"
            " duration = no-time-limit\n}\n")
    from behaviors.blackboard import Blackboard
    bb = Blackboard()
    bb.post("SPEED_SET", 2.0)                      # already set: initialize_ leaves it alone
    helm = load_helm(parse_bhv(text), blackboard=bb, domain=Domain(optional=frozenset({"heading", "depth"})))
    assert helm.bb.get("DEPLOY") == "false" and helm.bb.get("SPEED_SET") == 2.0
    helm.post("DEPLOY", "true")
    assert helm.step(0.0).speed_mps == 1.0
