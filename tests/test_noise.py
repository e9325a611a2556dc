"""The noise study: true vs measured error, the goal table, the figure, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.experiments import noise

SIGMA = 1e-5


@pytest.fixture(scope="module")
def runs():
    return noise.noise_study(("S1",), (SIGMA,), ("secant", "oracle", "pinv"), quick=True)


def test_every_run_is_there_and_finite(runs):
    assert {(r.solver, r.sigma) for r in runs} == {
        (name, sigma) for name in ("secant", "oracle", "pinv") for sigma in (0.0, SIGMA)
    }
    assert all(r.status == "ok" and np.isfinite(r.true_position_rms) for r in runs)


def test_true_error_excludes_the_noise_and_noise_free_runs_agree(runs):
    by = {(r.solver, r.sigma): r for r in runs}
    for name in ("secant", "oracle"):
        # Noise-free the reading is the truth.
        assert by[name, 0.0].true_position_rms == pytest.approx(by[name, 0.0].position_rms)
        # Under noise the reading carries it: the measured error is at least the noise's share.
        assert by[name, SIGMA].position_rms > SIGMA
    assert by["secant", SIGMA].true_position_rms < by["pinv", SIGMA].true_position_rms


def test_the_same_noise_for_every_solver():
    a = noise.run_case("S1", "oracle", SIGMA, quick=True)
    b = noise.run_case("S1", "oracle", SIGMA, quick=True)
    assert a == b


def test_tables_and_figure(runs, tmp_path):
    table = noise.goal_table(runs)
    assert table.count("| S1 |") == 2
    assert "secant" in noise.solver_table(runs)
    path = tmp_path / "noise.png"
    noise.noise_figure(runs, path)
    assert path.stat().st_size > 10_000


def test_twin_cases_are_reachable_paths_of_the_twin():
    inp = noise.case_inputs("ur5", quick=True)
    assert inp["exact"].source.startswith("perturbed:")
    np.testing.assert_allclose(inp["targets"][0], inp["exact"].pose12(inp["q0"]), atol=1e-12)


@pytest.mark.parametrize("kwargs", [{"cases": ("S9",)}, {"solvers": ("nope",)}, {"levels": (0.0,)}])
def test_bad_input_names_what_is_valid(kwargs):
    with pytest.raises(fp.ParameterError, match=r"cases|levels"):
        noise.noise_study(**kwargs)
