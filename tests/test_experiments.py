"""The paper reproduction: scenarios, singular configuration, `fpik paper --quick`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin import atomic
from fpik_pin.cli import main
from fpik_pin.experiments import criteria, report, study
from fpik_pin.experiments.paper import load_results, summary_markdown
from fpik_pin.experiments.pathdiag import Jump, path_diagnostics
from fpik_pin.experiments.runs import (
    FOLD_8DOF,
    RIVALS,
    SINGULAR,
    SINGULAR_8DOF,
    SINGULAR_8DOF_OWN,
    STUDIES,
    RunSpec,
    arms,
    run_one,
    scenario_inputs,
)
from fpik_pin.experiments.scenarios import Q_INI, QUICK_POINTS, SCENARIOS, scenario
from fpik_pin.experiments.singularity import (
    Q_FOLD_8DOF,
    Q_SINGULAR,
    Q_SINGULAR_8DOF,
    S_MID,
    find_fold_configuration,
    find_singular_configuration,
    fold_measure,
    sigma6,
    singular_arms,
)
from fpik_pin.metrics import summary

SINGULAR_TOL = 1e-8
#: Part of a row-space path's grid step outside row(J̆) at the step's midpoint (RK4, h = 1e-3).
ROW_SPACE_TOL = 1e-5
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
    assert len(list((quick_paper / "results").glob("*.npz"))) == (5 + len(STUDIES)) * len(RIVALS)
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


def _claim_rows(text: str) -> list[list[str]]:
    section = text.split("## Claims of Section 4", 1)[1].split("## All solvers", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and "**" in ln]
    return [[c.strip() for c in ln.strip("|").split(" | ")] for ln in rows]


def test_each_verdict_cause_and_criterion_follow_from_the_saved_runs(quick_paper):
    rows = _claim_rows((quick_paper / "report.md").read_text())
    recomputed = report.claims(*_saved(quick_paper))
    assert len(rows) == len(recomputed) == 6 + len(STUDIES)
    for (text, _, cause, criterion, verdict), claim in zip(rows, recomputed, strict=True):
        assert text == claim.text
        assert verdict == f"**{claim.verdict}**" and claim.verdict in criteria.OUTCOMES
        assert criterion == criteria.CLAIM_CRITERIA[claim.key] == claim.criterion
        assert cause == (claim.cause or "-")
    by = {c.text.split(":")[0]: c for c in recomputed}
    # S5's eigenvalue claim is structural on the 8-DoF arm; the fold study's jumps are folds.
    assert by["S5"].verdict in (criteria.TRIVIAL, criteria.CONFIRMED)
    assert next(c for c in recomputed if c.key == "S5-eigen").verdict == criteria.TRIVIAL
    fold = next(c for c in recomputed if c.text.startswith("Model-mismatch fold"))
    assert fold.cause == criteria.FOLD and fold.verdict == criteria.NOT_CONFIRMED


def _saved(out):
    results = load_results(out, quick=True)
    from fpik_pin.experiments.runs import eigenvalue_range

    return results, eigenvalue_range(results[RunSpec("S5", "fpi", True)])


def test_fold_study_jumps_are_classified_from_the_solvers_own_path(quick_paper):
    results, _ = _saved(quick_paper)
    runs = {spec.label: r for spec, r in results.items() if spec.scenario == FOLD_8DOF}
    analysis = study.analyse(FOLD_8DOF, runs, quick=True)
    pinv, fpi = analysis.paths["pinv"], analysis.paths["fpi"]
    assert not fpi.jumps and pinv.jumps
    jump = max(pinv.jumps, key=lambda j: j.step)
    assert jump.cause == criteria.FOLD
    assert jump.step > analysis.threshold and jump.min_re_eig <= criteria.FOLD_EIG
    assert min(jump.sigma_exact, jump.sigma_model) > criteria.SIGMA_SINGULAR
    # The deciding numbers are the path's own: recomputed at the configurations before the jump.
    before = pinv.result.q[max(0, jump.start - 1 - criteria.JUMP_WINDOW) : jump.peak]
    diag = path_diagnostics(*arms(FOLD_8DOF), before)
    assert diag.min_re_eig.min() == pytest.approx(jump.min_re_eig)
    assert diag.sigma_exact.min() == pytest.approx(jump.sigma_exact)


def _fake_jump(cause: str) -> Jump:
    return Jump(5, 5, 5, 0.5, 0.2, cause, 0.01, 0.01, -0.1, 89.0, 0.3, 1e-6, 1e-6)


@pytest.mark.parametrize(
    ("causes", "fpi_jumps", "verdict"),
    [
        ({k: criteria.SINGULAR_POSE for k in criteria.INVERSION_BASED}, False, criteria.CONFIRMED),
        ({"pinv": criteria.SINGULAR_POSE, "dls": criteria.FOLD}, False, criteria.PARTLY),
        ({k: criteria.FOLD for k in criteria.INVERSION_BASED}, False, criteria.NOT_CONFIRMED),
        ({}, False, criteria.NOT_CONFIRMED),
        (
            {k: criteria.SINGULAR_POSE for k in criteria.INVERSION_BASED},
            True,
            criteria.NOT_CONFIRMED,
        ),
    ],
)
def test_singularity_verdict_follows_the_classification(quick_paper, causes, fpi_jumps, verdict):
    r = fp.TrackResult.load(quick_paper / "results" / f"{SINGULAR_8DOF}_fpi.npz")
    analysis = study.analyse(SINGULAR_8DOF, {}, quick=True)
    for label in ("fpi", *criteria.INVERSION_BASED):
        jumps = [_fake_jump(causes[label])] if label in causes else []
        if label == "fpi" and fpi_jumps:
            jumps = [_fake_jump(criteria.BRANCH_SWITCH)]
        analysis.paths[label] = study.SolverPath(label, r, None, jumps, 0.0)
    _, cause, got = study.singularity_claim(analysis)
    assert got == verdict
    assert cause == (
        ", ".join(sorted(set(causes.values()), key=criteria.CAUSES.index)) or "no jump"
    )


def test_fold_configuration_and_row_space_paths(nominal, exact):
    assert abs(fold_measure(nominal, exact, Q_FOLD_8DOF)) < 1e-9
    assert min(sigma6(nominal, Q_FOLD_8DOF), sigma6(exact, Q_FOLD_8DOF)) > 0.02
    q, value = find_fold_configuration(nominal, exact, np.random.default_rng(0), trials=7)
    np.testing.assert_allclose(q, Q_FOLD_8DOF, atol=1e-9)
    assert value > 0.02
    for key, q_mid in ((SINGULAR_8DOF_OWN, Q_SINGULAR_8DOF), (FOLD_8DOF, Q_FOLD_8DOF)):
        inputs = scenario_inputs(key)
        s, q = inputs["s"], inputs["q_generating"]
        mid = int(np.argmin(np.abs(s - S_MID)))
        np.testing.assert_allclose(q[mid], q_mid, atol=1e-12)
        # Every step lies in the row space of the nominal Jacobian (to the RK4 step's order).
        for k in (100, mid + 150):
            J = nominal.jacobian6(0.5 * (q[k] + q[k + 1]))
            dq = q[k + 1] - q[k]
            off = np.linalg.norm(dq - np.linalg.pinv(J) @ J @ dq)
            assert off < ROW_SPACE_TOL * np.linalg.norm(dq)
        # det(J J̆ᵀ) is positive before S_MID and changes sign once, there.
        diag = path_diagnostics(nominal, exact, q[::10])
        signs = np.sign(diag.det_normalized)
        assert signs[0] > 0 and np.count_nonzero(np.diff(signs)) == 1
        assert abs(s[::10][np.flatnonzero(np.diff(signs))[0]] - S_MID) < 0.011
        if key == FOLD_8DOF:
            assert min(diag.sigma_exact.min(), diag.sigma_nominal.min()) > 0.02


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
    # An earlier run's pages and a figure no longer made (recorded in its manifest) are
    # stale; a file of the user's is not.
    manifest = quick_paper / atomic.MANIFEST
    (quick_paper / "pages").mkdir()
    stale = ["pages/S1.html", "fig02_gone.png"]
    for name in stale:
        (quick_paper / name).write_text("from an earlier run")
    manifest.write_text(json.dumps([*json.loads(manifest.read_text()), *stale]))
    (quick_paper / "notes.txt").write_text("mine")
    args = ["paper", "--quick", "--reuse", "--out", str(quick_paper), "--json", "--no-html"]
    capsys.readouterr()
    assert main(args) == 0
    written = json.loads(capsys.readouterr().out)
    assert Path(written["report"]).is_file() and len(written["figures"]) >= len(PAPER_FIGURES)
    assert sorted(int(p.name[3:5]) for p in quick_paper.glob("fig*.png")) == PAPER_FIGURES
    after = {p.name: p.stat().st_mtime_ns for p in (quick_paper / "results").glob("*.npz")}
    assert after == before  # nothing was rerun or rewritten
    assert not (quick_paper / "pages").exists() and (quick_paper / "notes.txt").exists()
    recorded = set(json.loads(manifest.read_text()))
    assert {f"results/{n}" for n in before} | {"report.md"} <= recorded


def test_an_interrupted_paper_run_leaves_the_earlier_set(quick_paper, monkeypatch, capsys):
    from fpik_pin.experiments import paper

    files = {p: p.read_bytes() for p in sorted(quick_paper.rglob("*")) if p.is_file()}

    def first_figure_then_ctrl_c(results, out, *args, **kwargs):
        (out / "fig03_S1_tracking.png").write_bytes(b"half a figure set")
        raise KeyboardInterrupt

    monkeypatch.setattr(paper, "write_figures", first_figure_then_ctrl_c)
    args = ["paper", "--quick", "--reuse", "--out", str(quick_paper), "--quiet", "--no-html",
            "--workers", "1"]  # fmt: skip
    assert main(args) == 130
    assert {p: p.read_bytes() for p in sorted(quick_paper.rglob("*")) if p.is_file()} == files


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
    assert claims[0] == "| claim of Section 4 | cause of the jumps | verdict |"
    assert len(claims) == 2 + 6 + len(STUDIES)
    with pytest.raises(fp.ResultFileError, match="S5 fpi"):
        summary_markdown(tmp_path)  # no saved runs


def test_paper_report_keeps_its_structure_and_states_its_time(quick_paper):
    text = (quick_paper / "report.md").read_text()
    heads = [ln for ln in text.splitlines() if ln.startswith("#")]
    expected = [
        "# fpik_pin: reproduction of Section 4",
        "## Claims of Section 4",
        "## All solvers at a glance",
        "## Warnings",
        "## Solvers",
        *[f"## {key}: " for key in SCENARIOS],
        "## Singularity studies",
        *[f"### {key}: " for key in STUDIES],
        "## Fig. 19: ",
        "## Sensor noise: ",
    ]
    assert len(heads) == len(expected)
    assert all(h.startswith(e) for h, e in zip(heads, expected, strict=True))
    header = text.split("## Claims of Section 4", 1)[0]
    for item in ("date", "machine", "command", "versions", "total wall time", "time"):
        assert f"\n- {item}: " in header
    timing = next(ln for ln in header.splitlines() if ln.startswith("- time: "))
    # The fixture's report may be the one --reuse rewrote: saved runs loaded, not run.
    assert ": runs " in timing or ": loading " in timing
    for section in ("diagnostics", "figures", "noise study", "report"):
        assert f"; {section} " in timing
    cpu = float(timing.split(" s wall, ", 1)[1].split(" s CPU", 1)[0])
    assert cpu > 0
