"""The paper reproduction: scenarios, singular configuration, `fpik paper --quick`."""

from __future__ import annotations

import re

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.cli import main
from fpik_pin.experiments import report
from fpik_pin.experiments.paper import summary_markdown
from fpik_pin.experiments.runs import (
    RIVALS,
    SINGULAR,
    SINGULAR_8DOF,
    RunSpec,
    run_one,
    scenario_inputs,
)
from fpik_pin.experiments.scenarios import Q_INI, QUICK_POINTS, SCENARIOS, scenario
from fpik_pin.experiments.singularity import (
    Q_SINGULAR,
    Q_SINGULAR_8DOF,
    find_singular_configuration,
    sigma6,
    singular_arms,
)
from fpik_pin.metrics import summary

SINGULAR_TOL = 1e-8
PAPER_FIGURES = list(range(3, 20))


def test_scenarios_follow_the_paper(nominal):
    assert list(SCENARIOS) == ["S1", "S2", "S3", "S4", "S5"]
    assert sorted(n for sc in SCENARIOS.values() for n in sc.figures.values()) == PAPER_FIGURES
    assert np.all(SCENARIOS["S2"].F[:9] == 0.5) and np.all(SCENARIOS["S2"].F[9:] == 1)
    assert SCENARIOS["S3"].W.tolist() == [1] * 6 + [0.01, 0.01]
    s, q, targets = SCENARIOS["S1"].trajectory(nominal)
    assert len(s) == 1001 and s[1] - s[0] == pytest.approx(1e-3)
    np.testing.assert_allclose(q[0], Q_INI)
    # S1 moves only q1, about the vertical axis: X3 stays constant (Section 4.2).
    assert np.all(np.ptp(q[:, 1:], axis=0) == 0)
    assert np.ptp(targets[:, 11]) < 1e-12
    s, q, _ = SCENARIOS["S4"].trajectory(nominal, quick=True)
    assert len(s) == QUICK_POINTS
    assert np.all(np.ptp(q[:, :6], axis=0) == 0) and np.ptp(q[:, 6]) > 0 and np.ptp(q[:, 7]) > 0


def test_unknown_scenario_and_rival_list_valid_names():
    with pytest.raises(fp.ParameterError, match="S1, S2, S3, S4, S5"):
        scenario("S9")
    with pytest.raises(fp.ParameterError, match="fpi, fpi-task"):
        RunSpec("S1", "magic")


@pytest.mark.parametrize("key", [SINGULAR, SINGULAR_8DOF])
def test_singular_configurations_are_singular_and_reproducible(key, exact):
    arm = singular_arms()[1] if key == SINGULAR else exact
    q_sing = Q_SINGULAR if key == SINGULAR else Q_SINGULAR_8DOF
    assert arm.nq == q_sing.size == (6 if key == SINGULAR else 8)
    assert sigma6(arm, q_sing) < SINGULAR_TOL
    q, value = find_singular_configuration(arm, np.random.default_rng(0))
    assert value < SINGULAR_TOL
    np.testing.assert_allclose(q, q_sing, atol=1e-6)
    inputs = scenario_inputs(key)
    mid = np.argmin(np.abs(inputs["s"] - 0.5))
    np.testing.assert_allclose(inputs["q_generating"][mid], q_sing, atol=1e-12)
    # The generating path is the exact arm's: its first target is where the tracking starts.
    np.testing.assert_allclose(inputs["targets"][0], arm.pose12(inputs["q0"]), atol=1e-12)


def test_locked_arm_is_the_full_arm_with_fixed_joints(exact, rng):
    locked = singular_arms()[1]
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        np.testing.assert_allclose(locked.pose12(q), exact.pose12(np.r_[q, 0.5, 0.4]), atol=1e-12)
    with pytest.raises(fp.ConfigurationError, match="joints: joint1"):
        exact.with_locked_joints({"joint9": 0.0})


def test_every_rival_runs_quick_and_oracle_beats_open_loop():
    results = {
        label: run_one(RunSpec("S1", label, quick=True)) for label in ("oracle", "open-loop", "fpi")
    }
    for r in results.values():
        assert r.ok and np.all(np.isfinite(r.q))
    assert summary(results["oracle"])["position_max"] < 1e-9
    assert summary(results["open-loop"])["position_rms"] > 0.5  # the model error costs ~1 m
    assert results["open-loop"].measurements == QUICK_POINTS
    assert results["fpi"].meta["scenario"] == "S1"
    assert set(RIVALS) >= {
        "fpi",
        "fpi-task",
        "fpi-off",
        "pinv",
        "dls",
        "svd",
        "jt",
        "broyden",
        "oracle",
    }


@pytest.fixture(scope="module")
def quick_paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    code = main(["paper", "--quick", "--out", str(out), "--quiet", "--workers", "2", "--no-html"])
    assert code == 0
    return out


def test_quick_paper_writes_all_17_figures_and_the_report(quick_paper):
    numbers = sorted(int(p.name[3:5]) for p in quick_paper.glob("fig*.png"))
    assert numbers == PAPER_FIGURES
    for png in quick_paper.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (quick_paper / "report.md").read_text()
    assert "## Claims of Section 4" in text and "## Singularity studies" in text
    assert len(list((quick_paper / "results").glob("*.npz"))) == 7 * len(RIVALS)
    assert not list(quick_paper.rglob("*.tmp*"))


def test_report_number_is_recomputed_from_the_saved_result(quick_paper):
    saved = fp.TrackResult.load(quick_paper / "results" / "S1_pinv.npz")
    text = (quick_paper / "report.md").read_text()
    section = text.split("## S1:", 1)[1].split("## S2:", 1)[0]
    row = next(line for line in section.splitlines() if line.startswith("| pinv |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    expected = summary(saved)
    assert cells[2] == f"{expected['position_rms']:.3g}"
    assert cells[7] == str(expected["measurements"])
    pe = saved.position_error[10:]
    assert float(cells[2]) == pytest.approx(np.sqrt(np.mean(pe**2)), rel=1e-2)


def test_claims_have_verdicts(quick_paper):
    text = (quick_paper / "report.md").read_text()
    verdicts = re.findall(r"\*\*(confirmed|not confirmed|partly)\*\*", text)
    assert len(verdicts) == 8


def test_claim_logic_reports_not_confirmed_when_false(nominal, exact):
    # Feed S1 as S2: identical orientation errors cannot "degrade".
    r = run_one(RunSpec("S1", "fpi", quick=True))
    fake = {RunSpec("S1", "fpi", True): r, RunSpec("S2", "fpi", True): r}
    claims = {c.text[:2]: c for c in report.claims(fake, None)}
    assert claims["S2"].verdict == "not confirmed"


def test_bad_workers_is_exit_2(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers" in err[0]


def test_reuse_rebuilds_figures_and_report_without_running(quick_paper, capsys):
    for png in quick_paper.glob("fig*.png"):
        png.unlink()
    before = {p.name: p.stat().st_mtime_ns for p in (quick_paper / "results").glob("*.npz")}
    args = ["paper", "--quick", "--reuse", "--out", str(quick_paper), "--quiet", "--no-html"]
    assert main(args) == 0
    assert sorted(int(p.name[3:5]) for p in quick_paper.glob("fig*.png")) == PAPER_FIGURES
    after = {p.name: p.stat().st_mtime_ns for p in (quick_paper / "results").glob("*.npz")}
    assert after == before  # nothing was rerun or rewritten


def test_reuse_without_saved_runs_or_of_the_other_length_is_exit_2(quick_paper, tmp_path, capsys):
    assert main(["paper", "--reuse", "--quick", "--out", str(tmp_path), "--quiet"]) == 2
    assert "saved runs missing" in capsys.readouterr().err
    assert main(["paper", "--reuse", "--out", str(quick_paper), "--quiet", "--no-html"]) == 2
    assert "quick" in capsys.readouterr().err


def test_summary_markdown_has_the_main_table_and_every_claim(quick_paper, tmp_path):
    text = summary_markdown(quick_paper, quick=True)
    tables = text.split("\n\n")
    assert len(tables) == 2
    assert tables[0].startswith("| solver | S1 pos RMS [m]")
    claims = tables[1].splitlines()
    assert claims[0] == "| claim of Section 4 | verdict |"
    assert len(claims) == 2 + 8
    with pytest.raises(fp.ResultFileError, match="S5 fpi"):
        summary_markdown(tmp_path)  # no saved runs
