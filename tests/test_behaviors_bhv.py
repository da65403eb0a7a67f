"""Reading and writing MOOS-IvP .bhv files, with the real missions in ../shared/data/moos-ivp."""

import pytest

from behaviors.bhv import load_helm, parse_bhv, read_bhv_file, write_bhv
from behaviors.depth import ConstantDepth
from behaviors.helm import Helm
from behaviors.modes import ModeSet
from behaviors.waypoint import Waypoint
from fleetplan.errors import UserError
from tests.conftest import shared_path

PLAIN_RUNNABLE = ["s1_alpha__alpha.bhv", "s2_bravo__bravo.bhv", "s3_charlie__charlie.bhv",
                  "s4_delta__delta.bhv", "s7_golf__golf.bhv", "s10_juliet__juliet.bhv",
                  "station-keep-uuv__davis.bhv", "minicourse__s13_alpha__alpha.bhv"]


@pytest.mark.parametrize("name", PLAIN_RUNNABLE)
def test_real_plain_file_loads_into_a_helm_that_runs(name):
    bhv = read_bhv_file(shared_path("moos-ivp", name))
    helm = load_helm(bhv)
    assert len(helm.behaviors) == len(bhv.behaviors) > 0
    helm.bb.set_nav(0, 0, 0, 0)
    helm.step(0.0)                     # every behaviour takes an iteration without error


def test_alpha_file_keeps_repeated_keys_in_order():
    bhv = read_bhv_file(shared_path("moos-ivp", "s1_alpha__alpha.bhv"))
    survey = bhv.behaviors[0]
    assert survey.kind == "BHV_Waypoint" and survey.name == "waypt_survey"
    assert survey.values("condition") == ["RETURN = false", "DEPLOY = true"]
    assert survey.values("wptflag")[:2] == ["PREV=$(PX),$(PY)", "NEXT=$(NX),$(NY)"]
    assert [(v, val) for v, val, _, _ in bhv.initialize] == [("DEPLOY", "false"), ("RETURN", "false")]


def test_unimplemented_behaviour_is_reported_with_file_line_and_name():
    path = shared_path("moos-ivp", "x1_legs__alpha.bhv")
    bhv = read_bhv_file(path)
    assert [(b.kind, b.line, b.name) for b in bhv.unsupported()] == [("BHV_LegRun", 11, "legs"),
                                                                      ("BHV_ZigZag", 66, "zig")]
    with pytest.raises(UserError) as exc:
        load_helm(bhv)
    assert exc.value.line == 11 and "BHV_LegRun" in str(exc.value) and str(path) in str(exc.value)


def test_nsplug_template_is_refused_without_values():
    with pytest.raises(UserError, match="nsplug template"):
        read_bhv_file(shared_path("moos-ivp", "m8_hugo__meta_jackal.bhv"))


def test_nsplug_template_expands_with_supplied_values():
    bhv = read_bhv_file(shared_path("moos-ivp", "m8_hugo__meta_jackal.bhv"), {"START_POS": "5,-7"})
    helm = load_helm(bhv)
    ret = helm.behavior("waypt_return")
    assert ret.engine.points == [(5.0, -7.0)]


def test_nsplug_defaults_ifdef_and_include(tmp_path):
    (tmp_path / "plug_depth.bhv").write_text("<tag><bhvs>\nBehavior = BHV_ConstantDepth\n{\n"
                                             "  name = d\n  depth = $(DEPTH:=12)\n  duration = no-time-limit\n}\n")
    meta = tmp_path / "meta_auv.bhv"
    meta.write_text("initialize DEPLOY = false\n#ifdef FAST\ninitialize SPD = 2.5\n#else\n"
                    "initialize SPD = 1.0\n#endif\n#include plug_depth.bhv <bhvs>\n")
    bhv = read_bhv_file(meta, {"FAST": ""})
    assert ("SPD", "2.5") in [(v, val) for v, val, _, _ in bhv.initialize]
    helm = load_helm(bhv)
    assert helm.behavior("d").depth == 12.0
    bhv = read_bhv_file(meta, {"DEPTH": "30"})
    assert ("SPD", "1.0") in [(v, val) for v, val, _, _ in bhv.initialize]
    assert load_helm(bhv).behavior("d").depth == 30.0


def test_unexpanded_macro_in_a_plain_file_names_the_line():
    text = "Behavior = BHV_Waypoint\n{\n  name = w\n  points = $(START_POS)\n}\n"
    with pytest.raises(UserError) as exc:
        load_helm(parse_bhv(text, "x.bhv"))
    assert exc.value.line == 4 and "nsplug" in str(exc.value)


def test_bad_parameter_names_the_file_line_and_key():
    text = "Behavior = BHV_ConstantDepth\n{\n  name = d\n  dpeth = 10\n}\n"
    with pytest.raises(UserError) as exc:
        load_helm(parse_bhv(text, "x.bhv"))
    assert (exc.value.path, exc.value.line, exc.value.key) == ("x.bhv", 4, "dpeth")


def test_unclosed_block_is_an_error():
    with pytest.raises(UserError, match="not closed"):
        parse_bhv("Behavior = BHV_Waypoint\n{\n  name = w\n")


def test_brace_and_else_variants_parse():
    text = ("set MODE = ACTIVE {\n DEPLOY = true\n} ELSE INACTIVE\n"
            "Behavior = BHV_ConstantDepth {\n name = d\n depth = 4  // metres\n duration = 10 }\n")
    bhv = parse_bhv(text)
    assert bhv.modes.entries[0].else_value == "INACTIVE"
    assert bhv.behaviors[0].values("depth") == ["4"]


def test_programmatic_helm_writes_bhv_that_reads_back_identically():
    modes = ModeSet()
    modes.add("MODE", "ACTIVE", ["DEPLOY = true"], else_value="INACTIVE")
    helm = Helm([Waypoint(name="leg1", points=[(0, 0), (100, 50.5)], speed=1.5, lead=8,
                          condition=["MODE == ACTIVE", "LEG = 1"], endflag=["LEG = 2", "DONE = 1"]),
                 ConstantDepth(name="depth", depth=10, duration="no-time-limit")],
                modes=modes, initialize=[("DEPLOY", "false"), ("LEG", "1")])
    text = write_bhv(helm)
    back = parse_bhv(text)
    assert [b.kind for b in back.behaviors] == ["BHV_Waypoint", "BHV_ConstantDepth"]
    assert back.behaviors[0].values("condition") == ["MODE == ACTIVE", "LEG = 1"]
    assert back.behaviors[0].values("points") == ["0,0:100,50.5"]
    assert back.modes.entries[0].else_value == "INACTIVE"
    again = write_bhv(load_helm(back))
    assert again == text


def test_real_file_round_trips_through_the_writer():
    bhv = read_bhv_file(shared_path("moos-ivp", "s4_delta__delta.bhv"))
    back = parse_bhv(write_bhv(bhv))
    assert [(b.kind, b.params and [(k, v) for k, v, _ in b.params]) for b in back.behaviors] == \
           [(b.kind, b.params and [(k, v) for k, v, _ in b.params]) for b in bhv.behaviors]
    assert [(e.var, e.value, e.else_value, [c.raw for c in e.conditions]) for e in back.modes.entries] == \
           [(e.var, e.value, e.else_value, [c.raw for c in e.conditions]) for e in bhv.modes.entries]


LEG_EXPORT = """// a per-leg export as the planner writes it
initialize DEPLOY = true
initialize LEG = 1

Behavior = BHV_Waypoint
{
  name = leg_1
  condition = DEPLOY = true
  condition = LEG = 1
  endflag = LEG = 2
  speed = 1.5
  capture_radius = 3
  points = 0,50
}

Behavior = BHV_Waypoint
{
  name = leg_2
  condition = DEPLOY = true
  condition = LEG = 2
  endflag = LEG = 3
  speed = 1.5
  capture_radius = 3
  points = 50,50
}

Behavior = BHV_ConstantDepth
{
  name = depth
  condition = DEPLOY = true
  depth = 6
  duration = no-time-limit
}
"""


def test_leg_counter_export_runs_leg_by_leg():
    from tests.test_helm_vehicle import KinematicVehicle, fly
    from behaviors.objective import Domain
    helm = load_helm(parse_bhv(LEG_EXPORT, "legs.bhv"), domain=Domain(max_depth_m=50.0))
    v = KinematicVehicle(speed_mps=1.5)
    fly(helm, v, 300.0, until=lambda h, t: h.bb.get("LEG") == 3.0)
    assert helm.bb.get("LEG") == 3.0
    assert abs(v.x_m - 50) < 3.5 and abs(v.y_m - 50) < 3.5
