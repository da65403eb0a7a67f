"""`fleetplan behaviors check FILE.bhv` as a user runs it."""

from fleetplan import cli
from tests.conftest import shared_path


def test_check_lists_behaviours_modes_and_variables(run_cli):
    p = run_cli("behaviors", "check", shared_path("moos-ivp", "s4_delta__delta.bhv"), timeout=60)
    assert p.returncode == 0, p.stderr
    assert "BHV_PeriodicSurface" in p.stdout and "MODE = ACTIVE:SURVEYING" in p.stdout
    assert "DEPLOY" in p.stdout.split("variables read:")[1]


def test_check_exits_2_naming_unimplemented_behaviours(run_cli):
    path = shared_path("moos-ivp", "x1_legs__alpha.bhv")
    p = run_cli("behaviors", "check", path, timeout=60)
    assert p.returncode == 2
    assert f"{path}:11: behaviour type BHV_LegRun ('legs') is not implemented" in p.stderr
    assert f"{path}:66:" in p.stderr


def test_check_refuses_a_template_and_expands_it_with_vars(capsys):
    path = shared_path("moos-ivp", "m8_hugo__meta_jackal.bhv")
    assert cli.main(["behaviors", "check", str(path)]) == 2
    assert "nsplug template" in capsys.readouterr().err
    assert cli.main(["behaviors", "check", str(path), "--var", "START_POS=0,0"]) == 0
    assert "(nsplug-expanded)" in capsys.readouterr().out


def test_check_of_a_missing_file_is_one_line_exit_2(capsys, tmp_path):
    assert cli.main(["behaviors", "check", str(tmp_path / "nope.bhv")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "nope.bhv" in err
