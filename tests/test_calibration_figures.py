"""The calibration study's figures: drawn from a real result, readable PNGs."""

from __future__ import annotations

import numpy as np

import fpik_pin as fp
from fpik_pin.calibration import calibrate, excitation_poses
from fpik_pin.experiments.calibration_figures import plot_noise_curve, plot_residuals
from fpik_pin.styles import indexed

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_residual_and_noise_figures_are_written(tmp_path):
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    q = excitation_poses(nominal, 20, rng=np.random.default_rng(1))
    measured = np.array([exact.pose12(qi) for qi in q])
    result = calibrate(nominal, q, measured)
    a = plot_residuals(result, tmp_path / "residuals.png", "residuals")
    rows = [
        {"method": m, "n": 20, "measure": "pose", "sigma": s, "position_rms": 2 * s}
        for m in ("random", "d-optimal")
        for s in (1e-5, 1e-4)
    ]
    cases = [("random", 20, "pose"), ("d-optimal", 20, "pose")]
    b = plot_noise_curve(rows, tmp_path / "noise.png", "noise", cases)
    for path in (a, b):
        assert path.read_bytes()[:8] == PNG_MAGIC


def test_indexed_styles_differ_for_the_first_dozen_curves():
    seen = {tuple(sorted(indexed(i).items())) for i in range(12)}
    assert len(seen) == 12
