"""Messages a user meets name the user's input, in the user's terms (API or command line),
never an internal name."""
from __future__ import annotations

import pytest

import gaitsearch as gs
from gaitsearch import cli


def test_an_unknown_keyword_is_named():
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) foo: the spectral"):
        gs.optimize(gs.Basis(), 1.0, foo=1)
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) bar: solver='fd'"):
        gs.optimize(gs.Basis(), 1.0, solver="fd", bar=1)
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) foo: method="):
        gs.evaluate(gs.limits.travelling_wave(), 1.0, foo=2)


def test_the_range_of_L_is_the_same_in_the_api_and_on_the_command_line(capsys, tmp_path):
    for L in (-1, 0):
        with pytest.raises(ValueError, match=r"L must be >= 1 \(L = 0 is allowed only with "
                                             rf"u_mean=True\), got {L}"):
            gs.Basis(L=L)
    assert gs.Basis(L=0, u_mean=True).size == 2
    out = str(tmp_path / "g.json")
    for L in ("-1", "0"):
        try:                                 # -1: the parser's error (SystemExit), 0: main's
            rc = cli.main(["optimize", "--lam", "1", "--L", L, "--out", out])
        except SystemExit as e:
            rc = e.code
        assert rc == cli.EXIT_USAGE
        err = capsys.readouterr().err
        assert "L must be >= 1 (" in err and "--u-mean" in err and "u_mean=True" not in err


def test_a_bad_strategy_on_the_command_line_lists_the_choices(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        cli.main(["search", "--lam", "1", "--n-samples", "10", "--strategy", "foo",
                  "--out", str(tmp_path / "s")])
    assert e.value.code == cli.EXIT_USAGE
    err = capsys.readouterr().err.splitlines()[-1]
    assert err == ("gaitsearch search: error: argument --strategy: invalid choice: 'foo' "
                   "(choose from 'blind', 'cem', 'ascent')")
    assert "None" not in err


def test_sweep_check_of_a_results_table_with_invalid_utf8(capsys, tmp_path):
    """A results.csv holding bytes that are not UTF-8 is stale (the next run rewrites it), not
    an error without a file name."""
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nname = "x"\n[[grid]]\nkind = "evaluate"\n'
                    'control = ["travelling_wave"]\nlam = [0.0, 1.0]\n')
    out = tmp_path / "run"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    with open(out / "results.csv", "ab") as f:
        f.write(b"\xbd\xff\xfe")
    capsys.readouterr()
    assert cli.main(["sweep", "--check", str(out)]) == cli.EXIT_FAILED
    text = capsys.readouterr().out
    assert "results.csv is missing or stale: the next run rewrites it" in text
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    assert cli.main(["sweep", "--check", str(out)]) == 0
