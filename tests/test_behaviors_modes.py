"""Hierarchical modes: `set MODE = X { ... } ELSE`, nested as ACTIVE:SURVEYING."""

from behaviors.bhv import parse_bhv
from behaviors.helm import Helm
from behaviors.modes import ModeSet
from behaviors.heading_speed import ConstantSpeed

DELTA_MODES = """
set MODE = ACTIVE {
  DEPLOY = true
} INACTIVE

set MODE = LOITERING {
  MODE = ACTIVE
  RETURN != true
  SURVEY != true
}

set MODE = RETURNING {
  MODE = ACTIVE
  RETURN = true
} SURVEYING
"""


def evaluate(**vals):
    ms = parse_bhv(DELTA_MODES).modes
    return ms.evaluate(vals.get)["MODE"]


def test_parent_failing_gives_the_parents_else_value():
    assert evaluate(DEPLOY="false", RETURN="false", SURVEY="false") == "INACTIVE"


def test_children_nest_under_their_parent():
    assert evaluate(DEPLOY="true", RETURN="false", SURVEY="false") == "ACTIVE:LOITERING"
    assert evaluate(DEPLOY="true", RETURN="true", SURVEY="false") == "ACTIVE:RETURNING"


def test_child_else_value_applies_only_while_the_parent_holds():
    assert evaluate(DEPLOY="true", RETURN="false", SURVEY="true") == "ACTIVE:SURVEYING"
    assert evaluate(DEPLOY="false", RETURN="false", SURVEY="true") == "INACTIVE"


def test_behaviour_conditions_match_the_nested_mode_by_field():
    ms = ModeSet()
    ms.add("MODE", "ACTIVE", ["DEPLOY = true"], else_value="INACTIVE")
    ms.add("MODE", "SURVEYING", ["MODE = ACTIVE", "SURVEY = true"])
    b = ConstantSpeed(name="spd", speed=1.0, duration="no-time-limit", condition="MODE == SURVEYING")
    helm = Helm([b], modes=ms)
    helm.bb.set_nav(0, 0, 0, 0)
    helm.post("DEPLOY", "true")
    helm.post("SURVEY", "true")
    d = helm.step(0.0)
    assert helm.bb.get("MODE") == "ACTIVE:SURVEYING"
    assert d.states["spd"] == "active"
    helm.post("DEPLOY", "false")
    d = helm.step(1.0)
    assert helm.bb.get("MODE") == "INACTIVE"
    assert d.states["spd"] == "idle"
