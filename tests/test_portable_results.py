"""Results and files a user can move and trust (issue 16): sources, twins, headers, truth."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin.cli import main
from fpik_pin.viz.scene import result_robots

SHORT = ["--duration", "0.02", "--iters-first", "5", "--first-points", "2", "--iters", "2",
         "--no-plots", "--quiet"]  # fmt: skip


def _cli(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_a_result_redraws_both_arms_from_another_folder(tmp_path, monkeypatch, capsys, caplog):
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    elsewhere.mkdir()
    monkeypatch.chdir(work)
    assert _cli(["perturb", "--robot", "ur5", "-o", "twin.urdf", "--seed", "3", "--quiet"],
                capsys)[0] == 0  # fmt: skip
    code, _, err = _cli(["track", "--robot", "ur5", "--exact", "twin.urdf", "--trajectory",
                         "line:0,0.01,0", "--out", "run", *SHORT], capsys)  # fmt: skip
    assert code in (0, 1), err
    monkeypatch.chdir(elsewhere)
    result = fp.TrackResult.load(work / "run" / "result.npz")
    _, real = result_robots(result)
    assert real is not None and Path(real.source).is_absolute()
    with caplog.at_level(logging.WARNING):
        code, out, err = _cli(
            ["view", work / "run" / "result.npz", "--html", "p.html", "--json"], capsys
        )
    assert code == 0 and "not drawing the real arm" not in caplog.text + err
    assert Path(json.loads(out)["html"]).resolve() == (elsewhere / "p.html").resolve()


def test_a_twin_made_on_the_fly_is_redrawn_from_the_result(tmp_path, capsys):
    code, _, err = _cli(["track", "--robot", "ur5", "--perturb-seed", "2", "--trajectory",
                         "line:0,0.01,0", "--out", tmp_path / "run", *SHORT], capsys)  # fmt: skip
    assert code in (0, 1), err
    _, real = result_robots(fp.TrackResult.load(tmp_path / "run" / "result.npz"))
    assert real is not None and real.source.startswith("perturbed:")
    twin = fp.Robot.from_urdf(tmp_path / "run" / "exact.urdf")
    q = real.middle_configuration() + 0.2
    np.testing.assert_allclose(real.pose12(q), twin.pose12(q), atol=1e-12)


def test_view_takes_the_real_arm_with_exact(tmp_path, capsys, monkeypatch):
    import fpik_pin.viz as viz

    assert _cli(["perturb", "--robot", "ur5", "-o", tmp_path / "twin.urdf", "--seed", "4",
                 "--quiet"], capsys)[0] == 0  # fmt: skip
    _cli(["track", "--robot", "ur5", "--trajectory", "line:0,0.01,0", "--out", tmp_path / "run",
          *SHORT], capsys)  # fmt: skip
    seen = {}

    def spy(result, robot, path, **options):
        seen.update(options)
        return Path(path)

    monkeypatch.setattr(viz, "write_html", spy)
    code, _, err = _cli(["view", tmp_path / "run" / "result.npz", "--html", tmp_path / "p.html",
                         "--exact", tmp_path / "twin.urdf"], capsys)  # fmt: skip
    assert code == 0, err
    assert seen["real_robot"].source == str((tmp_path / "twin.urdf").resolve())


def test_perturbed_twins_keep_working_meshes_and_are_indented(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _cli(["perturb", "--robot", "ur5", "-o", "sub/twin.urdf", "--seed", "0", "--quiet"],
                capsys)[0] == 0  # fmt: skip
    text = (tmp_path / "sub" / "twin.urdf").read_text()
    lines = text.splitlines()
    assert len(lines) > 100 and all(len(line) < 300 for line in lines)  # one element a line
    import re

    meshes = re.findall(r'<mesh filename="([^"]+)"', text)
    assert meshes and all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)
    twin, _ = fp.perturb.perturbed_twin(fp.load_robot("ur5"), np.random.default_rng(0))
    assert "package://" not in twin.urdf_xml


def test_joint_names_head_the_joints_csv_and_the_true_error_is_printed(tmp_path, capsys):
    code, out, err = _cli(
        ["track", "--robot", "ur5", "--perturb-seed", "1", "--noise-position", "1e-4",
         "--trajectory", "line:0,0.01,0", "--out", tmp_path / "run", "--duration", "0.05",
         "--no-plots"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    header = (tmp_path / "run" / "joints.csv").read_text().splitlines()[0]
    assert header.split(",") == ["s", *fp.load_robot("ur5").joint_names]
    assert "true error (the arm itself, not its noisy reading): position rms" in out
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["true_position_rms"] < m["position_rms"]  # the noise is in the reading, not the arm
