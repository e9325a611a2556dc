"""The `fpik` entry point: subcommand discovery, exit codes, output hygiene."""

from __future__ import annotations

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


def test_help_and_version_exit_0(capsys):
    assert main(["--help"]) == 0
    assert "paper" in capsys.readouterr().out
    assert main(["--version"]) == 0
    assert "fpik_pin" in capsys.readouterr().out


def test_demo_prints_both_arms(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "nominal [12.5  4.5  8. ]" in out and "exact [14.   4.6  8.5]" in out


def test_closed_pipe_is_not_a_traceback(monkeypatch, capfd):
    import fpik_pin.cli.demo as demo

    def broken(args):
        raise BrokenPipeError

    monkeypatch.setattr(demo, "run", broken)
    assert main(["demo"]) == 0
    assert "Traceback" not in capfd.readouterr().err
