"""The solver options of ``fpik track`` / ``fpik solve``: generated from the declarations."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.cli import _solver_options
from fpik_pin.cli._solver_options import (
    SOLVER_OPTIONS,
    add_solver_options,
    build_solver,
    solver_options,
)
from fpik_pin.solvers import Flag, Real, StepResult
from tests.helpers import assert_bad_input, run_cli

#: The solver flags the CLI had before they were generated: they must keep working.
FLAGS_BEFORE = (
    "--R-a", "--lambda-a", "--counter-rotation", "--q-pp-max", "--limiter", "--eps-a", "--aortb",
    "--gain", "--rcond", "--mu", "--adaptive", "--sigma-threshold", "--mu-max", "--threshold",
    "--sweeps", "--anchor", "--F", "--W",
)  # fmt: skip


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(exit_on_error=False)
    add_solver_options(parser, "fpi")
    return parser.parse_args(argv)


def test_every_declared_parameter_has_one_option_naming_its_solvers():
    by_param = {o.param: o for o in SOLVER_OPTIONS}
    assert len(by_param) == len(SOLVER_OPTIONS)
    for name, cls in fp.SOLVERS.items():
        for param, decl in cls.parameters().items():
            option = by_param[param]
            assert option.flag == "--" + param.replace("_", "-")
            assert name in option.solvers
            assert name in option.help or option.help.endswith("every solver (default all 1)")
            if decl.unit:
                assert f"[{decl.unit}]" in option.help, option.help
    assert set(by_param) == {p for cls in fp.SOLVERS.values() for p in cls.parameters()}
    assert set(FLAGS_BEFORE) <= {o.flag for o in SOLVER_OPTIONS}
    assert [o.flag for o in SOLVER_OPTIONS][-2:] == ["--F", "--W"]


def test_options_reach_the_solver_with_their_declared_types():
    args = parse("--solver", "fpi", "--R-a", "AUTO", "--lambda-a", "1e-3", "--F", "0.5")
    solver = build_solver(args, fp.ModelPlant(fp.paper_arm("exact")))
    assert solver.R_a == "auto" and solver.lambda_a == 1e-3
    np.testing.assert_array_equal(solver.F, np.full(12, 0.5))
    assert build_solver(parse("--solver", "dls", "--adaptive"), None).adaptive is True
    assert build_solver(parse("--solver", "fpi-krylov", "--sweeps", "3"), None).sweeps == 3
    broyden = build_solver(parse("--solver", "broyden", "--reset-on-growth", "2"), None)
    assert broyden.reset_on_growth == 2.0


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--sweeps", "1.5"], "sweeps must be an integer >= 1, got '1.5'"),
        (["--lambda-a", "nan"], "lambda_a must be a finite number > 0"),
        (["--R-a", "big"], "R_a must be a finite number >= 1e-09 or \"auto\", got 'big'"),
        (["--reset-on-growth", "1"], "reset_on_growth must be a finite number > 1"),
        (["--F", "0.5,x"], "F must be one number or 12 numbers"),
        (["--limiter", "soft"], "invalid choice"),
    ],
)
def test_bad_values_fail_at_parse_time_naming_the_flag(argv, fragment):
    with pytest.raises(argparse.ArgumentError) as info:
        parse(*argv)
    assert argv[0] in str(info.value) and fragment in str(info.value)


def test_an_option_of_another_solver_is_an_error_listing_the_right_ones():
    with pytest.raises(fp.ParameterError, match="--mu does not apply to solver fpi; its options"):
        build_solver(parse("--solver", "fpi", "--mu", "1"), None)
    with pytest.raises(fp.ParameterError, match=r"options: --gain, --threshold, --F, --W$"):
        build_solver(parse("--solver", "svd", "--sweeps", "2"), None)


def test_the_oracle_gets_its_model_from_the_plant():
    exact = fp.paper_arm("exact")
    oracle = build_solver(parse("--solver", "oracle", "--gain", "0.5"), fp.ModelPlant(exact))
    assert oracle.exact is exact and oracle.gain == 0.5
    with pytest.raises(fp.ParameterError, match="needs a ModelPlant"):
        build_solver(parse("--solver", "oracle"), object())


class _Toy(fp.Solver):
    def step(self, robot, q, measured, target):
        return StepResult(q)


class LooseGain(_Toy):
    name = "toy-loose"
    gain = Real(0.5, "step fraction", gt=0)


class StrictGain(_Toy):
    name = "toy-strict"
    gain = Real(2.0, "step factor", gt=1)


class SwitchGain(_Toy):
    name = "toy-switch"
    gain = Flag(False, "gain on")


def test_differing_rules_of_one_name_are_checked_by_the_chosen_solver(monkeypatch):
    monkeypatch.setitem(fp.SOLVERS, LooseGain.name, LooseGain)
    monkeypatch.setitem(fp.SOLVERS, StrictGain.name, StrictGain)
    monkeypatch.setattr(_solver_options, "SOLVER_OPTIONS", solver_options())
    (gain,) = [o for o in _solver_options.SOLVER_OPTIONS if o.param == "gain"]
    assert not gain.checked and "type" not in gain.kwargs
    assert "step fraction" in gain.help and "step factor" in gain.help
    assert build_solver(parse("--solver", "toy-loose", "--gain", "0.5"), None).gain == 0.5
    with pytest.raises(fp.ParameterError, match="--gain: gain must be a finite number > 1"):
        build_solver(parse("--solver", "toy-strict", "--gain", "0.5"), None)


def test_a_switch_and_a_value_under_one_name_cannot_share_a_flag():
    with pytest.raises(TypeError, match="gain"):
        solver_options({"toy-loose": LooseGain, "toy-switch": SwitchGain})


@pytest.mark.parametrize("command", ["solve", "track"])
def test_a_noise_seed_without_noise_is_refused(tmp_path, capsys, command):
    """--noise-seed with no --noise-position / --noise-rotation was accepted and seeded nothing."""
    track = ["track", "--robot", "ur5", "--trajectory", "line:0,0.01,0", "--out", tmp_path / "o"]
    solve = ["solve", "--robot", "ur5", "--position", "0.3,0.1,0.4"]
    argv = track if command == "track" else solve
    assert_bad_input([*argv, "--noise-seed", "3"], capsys, "--noise-seed", "--noise-position")


def test_a_noise_seed_with_a_plug_in_plant_is_refused(tmp_path, capsys):
    argv = ["solve", "--robot", "ur5", "--position", "0.3,0.1,0.4", "--noise-seed", "3",
            "--plant", "tests.helpers:Sensor"]  # fmt: skip
    assert_bad_input(argv, capsys, "--plant replaces --noise-seed")


def test_a_noise_seed_seeds_the_noise(capsys):
    """Given with noise, the seed is taken: two seeds, two readings (the default is seed 0)."""
    base = ["solve", "--robot", "ur5", "--position", "0.3,0.1,0.4", "--noise-position", "1e-3",
            "--max-iter", "3", "--json"]  # fmt: skip
    runs = {}
    for seed in ([], ["--noise-seed", "0"], ["--noise-seed", "5"]):
        code, out, err = run_cli([*base, *seed], capsys)
        assert code in (0, 1), err
        runs[tuple(seed)] = json.loads(out)["q"]
    assert runs[()] == runs[("--noise-seed", "0")] != runs[("--noise-seed", "5")]
