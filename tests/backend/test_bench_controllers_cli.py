"""``laseralign bench controllers``: the Monte Carlo seeds flag is checked before anything runs."""

from backend.cli import main


def test_bad_mc_seeds_are_refused_with_the_flag_named(capsys):
    assert main(["bench", "controllers", "--mc-seeds", "1,x", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--mc-seeds must be comma-separated integers" in err and "'1,x'" in err
