"""Solver styles: one fixed, distinct style per solver; coincident curves and floors marked."""

from __future__ import annotations

import numpy as np
import pytest

from fpik_pin import plots_comparison, styles
from fpik_pin.experiments.runs import RIVALS

#: A solver name the style table does not know (e.g. one added later).
NEW_SOLVERS = ("secant-2", "my-solver", "x")


def _key(label: str) -> tuple:
    st = styles.style(label)
    return (st["color"], st["linestyle"], st.get("marker"))


def test_every_solver_has_its_own_style_and_the_paper_fpi_stands_out():
    labels = [*RIVALS, *NEW_SOLVERS]
    keys = [_key(lab) for lab in labels]
    assert len(set(keys)) == len(keys)
    fpi = styles.style("fpi")
    others = [styles.style(lab) for lab in labels if lab != "fpi"]
    assert all(fpi["linewidth"] > st["linewidth"] for st in others)
    assert all(fpi.get("zorder", 0) > st.get("zorder", 2) for st in others)
    # Fixed: the same style on every call (so in every figure).
    assert styles.style("my-solver") == styles.style("my-solver")
    assert styles.family("my-solver") == styles.OTHER_FAMILY
    assert {styles.family(lab) for lab in RIVALS} <= set(styles.FAMILIES)


def test_coincident_curves_are_named_after_their_reference():
    y = np.logspace(-3, -6, 50)
    same = styles.coincident({"fpi-krylov": y, "pinv": y * (1 + 1e-4), "dls": y * 1.5, "svd": y})
    assert same == {"fpi-krylov": "pinv", "svd": "pinv"}
    assert styles.legend_label("svd", same) == "svd (= pinv)"
    assert styles.legend_label("dls", same) == "dls"


def test_floor_note_only_when_a_value_is_below_the_floor():
    assert styles.floor_note([np.array([1e-3, 1.4e-14])], 1e-12) == (
        "values below 1e-12 drawn at 1e-12"
    )
    assert styles.floor_note([np.array([1e-3, 1e-9])], 1e-12) is None


@pytest.mark.parametrize("labels", [list(RIVALS), ["fpi", "pinv", "secant", "my-solver"]])
def test_family_figure_draws_each_solver_distinguishably(labels):
    s = np.linspace(0, 1, 40)
    curves = {lab: (s, np.full(40, 1e-3 * (i + 1))) for i, lab in enumerate(labels)}
    curves[labels[-1]] = (s, np.full(40, 1e-20))  # below the floor
    fig = plots_comparison.family_figure(
        curves, "t", "error [m]", plots_comparison.COMPARISON_FLOOR
    )
    seen = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            name = line.get_label().split(" (= ")[0]
            key = (line.get_color(), line.get_linestyle(), line.get_marker())
            assert seen.setdefault(name, key) == key  # the same style in every panel
    assert set(seen) == set(labels)
    assert len(set(seen.values())) == len(labels)
    # The paper FPI is drawn in every panel as the reference.
    assert all(
        "fpi" in [ln.get_label() for ln in ax.get_lines()] for ax in fig.axes if ax.get_visible()
    )
    assert any("values below 1e-16 drawn at 1e-16" in ax.get_ylabel() for ax in fig.axes)
