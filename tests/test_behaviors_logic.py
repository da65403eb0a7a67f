"""Logic conditions as MOOS-IvP's lib_logic evaluates them."""

import pytest

from behaviors.logic import Condition, field_match
from fleetplan.errors import UserError


def ev(text, **vals):
    return Condition(text).evaluate(vals.get)


def test_double_equals_matches_a_mode_by_field():
    assert ev("MODE == SURVEYING", MODE="ACTIVE:SURVEYING")
    assert ev("MODE == ACTIVE", MODE="ACTIVE:SURVEYING")
    assert not ev("MODE == SURVEY", MODE="ACTIVE:SURVEYING")


def test_single_equals_compares_strings_exactly():
    assert not ev("MODE = SURVEYING", MODE="ACTIVE:SURVEYING")
    assert ev("MODE = ACTIVE:SURVEYING", MODE="ACTIVE:SURVEYING")
    assert not ev("DEPLOY = true", DEPLOY="TRUE")


def test_field_match_needs_consecutive_fields():
    assert field_match("A:B:C", "B:C")
    assert not field_match("A:B:C", "A:C")


def test_condition_on_an_unposted_variable_is_false_even_for_not_equal():
    assert not ev("RETURN != true")
    assert ev("RETURN != true", RETURN="false")


def test_numbers_compare_numerically_and_numeric_strings_count():
    assert ev("NAV_DEPTH > 9.5", NAV_DEPTH=10.0)
    assert ev("LEG = 3", LEG=3.0)
    assert ev("LEG >= 3", LEG="3")
    assert not ev("LEG < 3", LEG="three")


def test_and_or_not_and_parentheses():
    vals = dict(A="1", B="2", C="x")
    assert ev("(A = 1) and (B = 2)", **vals)
    assert ev("A = 1 and B = 2", **vals)
    assert ev("A = 9 or B = 2 and C = x", **vals)        # and binds tighter than or
    assert not ev("(A = 9 or B = 2) and C = y", **vals)
    assert ev("!(C = y)", **vals)
    assert ev("(A = 1) AND !(C = y)", **vals)


def test_right_side_may_name_a_variable():
    assert ev("NAV_X > $(LIMIT_X)", NAV_X=5.0, LIMIT_X=4.0)
    assert not ev("NAV_X > $(LIMIT_X)", NAV_X=5.0)


def test_quoted_literals_are_stripped():
    assert ev('STATUS = "done"', STATUS="done")


def test_a_malformed_condition_is_a_user_error():
    with pytest.raises(UserError):
        Condition("(A = 1")
    with pytest.raises(UserError):
        Condition("JUST_A_NAME")
