"""The `fpik` entry point: subcommand discovery, exit codes, output hygiene."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from fpik_pin.cli import build_parser, command_modules, main

EXPECTED = {"paper", "track", "solve", "view", "perturb", "robots", "demo"}


def test_every_subcommand_is_discovered():
    names = {m.rsplit(".", 1)[1] for m in command_modules()}
    assert names >= EXPECTED
    parser = build_parser()
    assert parser.prog == "fpik"


def test_unknown_command_is_one_line_and_exit_2(capsys):
    assert main(["frobnicate"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice" in err[0]


@pytest.mark.parametrize(
    "argv, first",
    [
        (["frobnicate"], "fpik: error: argument COMMAND"),
        (["demo", "--seed", "abc"], "fpik demo: error: argument --seed"),
        (["track", "--robot", "paper"], "fpik track: error: the following arguments"),
        (["robots", "--frobnicate"], "fpik robots: error: unrecognized arguments: --frobnicate"),
        (["demo", "--seed", "1", "extra"], "fpik demo: error: unrecognized arguments: extra"),
    ],
)
def test_usage_errors_read_like_every_other_bad_input(argv, first, capsys):
    """Usage errors had no "error:" (``fpik demo: argument --seed: ...``) and an unknown option
    was blamed on bare ``fpik``; every bad-input line is now ``fpik CMD: error: ...``."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(first), err


def test_help_and_version_exit_0(capsys):
    assert main(["--help"]) == 0
    assert "paper" in capsys.readouterr().out
    assert main(["--version"]) == 0
    assert "fpik_pin" in capsys.readouterr().out


def test_demo_prints_both_arms(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "nominal [12.5  4.5  8. ]" in out and "exact [14.   4.6  8.5]" in out


def test_demo_json_and_quiet(capsys):
    assert main(["demo", "--json", "--seed", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["configurations"]
    assert out["seed"] == 3 and len(rows) == 4 and rows[0]["q"] == [0.0] * 8
    np.testing.assert_allclose(rows[0]["nominal"], [12.5, 4.5, 8.0], atol=1e-12)
    for r in rows:
        gap = np.linalg.norm(np.subtract(r["nominal"], r["exact"]))
        assert r["distance"] == pytest.approx(gap, rel=1e-12) and r["distance"] > 0
    assert main(["demo", "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_every_subcommand_has_json_and_quiet():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, command in sub.choices.items():
        options = {o for a in command._actions for o in a.option_strings}
        assert {"--json", "--quiet", "--help"} <= options, name


def test_closed_pipe_is_not_a_traceback(monkeypatch, capfd):
    import fpik_pin.cli.demo as demo

    def broken(args):
        raise BrokenPipeError

    monkeypatch.setattr(demo, "run", broken)
    assert main(["demo"]) == 0
    assert "Traceback" not in capfd.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["track", "--robot", "paper", "--trajectory", "joint:1:0.1sin", "--out", ""],
        ["calibrate", "--robot", "paper", "--excite", "30", "-o", ""],
        ["calibrate", "--robot", "paper", "--excite", "30", "--save", ""],
        ["perturb", "--robot", "ur5", "-o", ""],
        ["paper", "--out", ""],
        ["view", "no_such.npz", "--html", ""],
    ],
    ids=["track--out", "calibrate-o", "calibrate--save", "perturb-o", "paper--out", "view--html"],
)
def test_an_empty_output_path_is_bad_input(argv, tmp_path, monkeypatch, capsys):
    # "" is no path: --out "" wrote a run's files into the working directory, and calibrate
    # -o "" wrote nothing and said nothing.
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "empty" in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_every_subcommand_help_describes_it():
    """``fpik demo --help`` had no description, only its options."""
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, command in sub.choices.items():
        assert command.description and len(command.description) > 40, name


@pytest.mark.parametrize("command, option", [("track", "--trajectory"), ("solve", "--target")])
def test_trajectory_file_options_name_every_format_they_read(command, option):
    """--trajectory and --target read TUM files, which their help left out."""
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    (action,) = [a for a in sub.choices[command]._actions if option in a.option_strings]
    for fmt in (".csv", ".npz", "TUM", ".tum", ".txt"):
        assert fmt in action.help, (option, fmt)


#: A complete ``fpik track`` command line but for the option under test.
TRACK_UR5 = ["track", "--robot", "ur5", "--trajectory", "line:0,0,0.1", "--out", "o"]


@pytest.mark.parametrize(
    "argv, dest, value",
    [
        (["solve", "--robot", "panda", "--position", "-0.4,0.1,0.5"], "position", [-0.4, 0.1, 0.5]),
        (["solve", "--robot", "panda", "--position", "-1e-1,0,0.5"], "position", [-0.1, 0, 0.5]),
        (["solve", "--robot", "panda", "--quat", "-.5,.5,.5,.5"], "quat", [-0.5, 0.5, 0.5, 0.5]),
        ([*TRACK_UR5, "--q0", "-0.1,0,0,0,0,0"], "q0", "-0.1,0,0,0,0,0"),
    ],
)
def test_a_comma_list_may_start_with_a_minus_sign(argv, dest, value):
    """``--position -0.4,0.1,0.5`` was "expected one argument": argparse before Python 3.13
    took the value for an unknown option."""
    args = build_parser().parse_args(argv)
    got = getattr(args, dest)
    assert (got == value) if isinstance(value, str) else np.allclose(got, value)


def test_a_negative_comma_list_gets_the_option_s_own_message(capsys):
    argv = ["calibrate", "--robot", "ur5", "--perturb-seed", "0", "--excite", "20"]
    assert main([*argv, "--prior", "-1,2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--prior" in err[0] and "> 0" in err[0], err
