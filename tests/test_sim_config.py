"""sim_stub parameter files: defaults, vehicle and ship model files, errors that name the key."""

from __future__ import annotations

import tomllib

import pytest

from fleetplan.errors import UserError
from sim_stub.config import (MISSIONS, SIM_DEFAULTS, VEHICLE_DEFAULTS, load_ship_model, load_sim_config,
                             load_vehicle_params)


def test_default_toml_states_the_built_in_defaults():
    with open(MISSIONS / "sim" / "default.toml", "rb") as fh:
        assert tomllib.load(fh) == SIM_DEFAULTS


def test_auv_toml_states_the_built_in_vehicle():
    with open(MISSIONS / "vehicles" / "auv.toml", "rb") as fh:
        assert tomllib.load(fh) == VEHICLE_DEFAULTS


def test_unknown_key_is_an_error_naming_file_and_key(tmp_path):
    p = tmp_path / "sim.toml"
    p.write_text("[compass]\nnoise_degs = 1.0\n")
    with pytest.raises(UserError) as e:
        load_sim_config(p)
    assert e.value.key == "compass.noise_degs" and str(p) in str(e.value)


def test_a_number_given_as_text_is_an_error(tmp_path):
    p = tmp_path / "sim.toml"
    p.write_text('[depth]\nnoise_m = "small"\n')
    with pytest.raises(UserError, match="not a number"):
        load_sim_config(p)


def test_overrides_merge_over_a_file(tmp_path):
    p = tmp_path / "sim.toml"
    p.write_text("[ranging]\ninterval_s = 30.0\n")
    cfg = load_sim_config(p, overrides={"ranging": {"mode": "one_way"}})
    assert cfg["ranging"]["interval_s"] == 30.0 and cfg["ranging"]["mode"] == "one_way"
    assert cfg["compass"]["rate_hz"] == 4.0


def test_bad_ranging_mode_is_refused():
    with pytest.raises(UserError) as e:
        load_sim_config(overrides={"ranging": {"mode": "sonar"}})
    assert e.value.key == "ranging.mode"


def test_ship_model_has_15_to_25_dipoles_along_the_keel():
    m = load_ship_model("generic_60m")
    n = len(m["dipoles"]["x_m"])
    assert 15 <= n <= 25
    assert len(m["dipoles"]["permanent_am2"]) == n
    assert max(abs(x) for x in m["dipoles"]["x_m"]) < m["ship"]["length_m"] / 2


def test_missing_vehicle_model_file_is_an_error(tmp_path):
    with pytest.raises(UserError):
        load_vehicle_params(tmp_path / "nope.toml")


def test_bayview_course_has_four_bottom_transponders_and_a_piling():
    cfg = load_sim_config(MISSIONS / "sim" / "bayview.toml")
    assert len(cfg["ranging"]["beacons"]) == 4 and len(cfg["pilings"]) == 1
