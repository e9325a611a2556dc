"""Output sets (issue 17 group 3): complete or absent, an earlier run's files never kept.

``atomic.output_set`` (a directory's set of files) and ``atomic.file_set`` (files anywhere)
are tested here directly; the commands that use them (``fpik calibrate -o/--save``, the paper
arms' URDFs, the calibration study) through their public entry points. ``fpik track --out`` is
in ``tests/test_result_files.py``, ``fpik paper --out`` in ``tests/test_experiments.py``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from fpik_pin import atomic, paper_arms
from fpik_pin.exceptions import OutputError
from tests.helpers import assert_bad_input, run_cli


def _files(directory: Path) -> dict[str, bytes]:
    """Every file under ``directory`` by relative name (hidden ones too)."""
    return {
        p.relative_to(directory).as_posix(): p.read_bytes()
        for p in sorted(directory.rglob("*"))
        if p.is_file()
    }


def _write(outputs: atomic.OutputSet, files: dict[str, str]) -> None:
    for name, text in files.items():
        outputs.path(name).write_text(text)


@pytest.fixture
def earlier(tmp_path) -> Path:
    """A directory holding an earlier run's set (a.txt, sub/b.txt, pages/c.html) and notes.txt."""
    out = tmp_path / "out"
    with atomic.output_set(out) as outputs:
        _write(outputs, {"a.txt": "old a", "sub/b.txt": "old b", "pages/c.html": "old c"})
    (out / "notes.txt").write_text("mine")
    return out


def test_a_new_set_replaces_the_recorded_one_and_leaves_other_files(earlier):
    with atomic.output_set(earlier) as outputs:
        _write(outputs, {"a.txt": "new a", "sub/d.txt": "new d"})
    files = _files(earlier)
    assert json.loads(files.pop(atomic.MANIFEST)) == ["a.txt", "sub/d.txt"]
    # b.txt and c.html were the earlier run's: gone, and pages/ with them; notes.txt stays.
    assert files == {"a.txt": b"new a", "sub/d.txt": b"new d", "notes.txt": b"mine"}
    assert not (earlier / "pages").exists()
    assert sorted(p.name for p in earlier.iterdir()) == [atomic.MANIFEST, "a.txt", "notes.txt",
                                                         "sub"]  # fmt: skip


def test_the_names_a_command_may_write_are_stale_without_a_manifest(tmp_path):
    (tmp_path / "errors.png").write_text("from a run before manifests")
    (tmp_path / "other.png").write_text("not ours")
    with atomic.output_set(tmp_path, ("errors.png", "metrics.json")) as outputs:
        _write(outputs, {"metrics.json": "{}"})
    assert sorted(p.name for p in tmp_path.iterdir()) == [atomic.MANIFEST, "metrics.json",
                                                          "other.png"]  # fmt: skip


@pytest.mark.parametrize("fault", [RuntimeError("solver failed"), KeyboardInterrupt()])
def test_a_run_interrupted_after_its_first_file_leaves_the_earlier_set(earlier, fault):
    before = _files(earlier)
    with pytest.raises(type(fault)), atomic.output_set(earlier) as outputs:
        _write(outputs, {"a.txt": "new a"})
        raise fault
    assert _files(earlier) == before
    assert [p.name for p in earlier.iterdir() if p.name.startswith(".fpik-out-")] == []


def test_a_failing_run_into_a_new_directory_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), atomic.output_set(tmp_path / "new") as outputs:
        _write(outputs, {"a.txt": "x"})
        raise RuntimeError
    assert not (tmp_path / "new").exists()


def test_a_replacement_that_fails_half_way_puts_the_earlier_files_back(earlier, monkeypatch):
    before = _files(earlier)
    real, calls = os.replace, []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 2:  # the second file of the new set: disk full
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", flaky)
    with pytest.raises(OutputError, match="No space left"), atomic.output_set(earlier) as outputs:
        _write(outputs, {"a.txt": "new a", "sub/b.txt": "new b", "z.txt": "new z"})
    monkeypatch.setattr(atomic.os, "replace", real)
    assert _files(earlier) == before
    assert not [p for p in earlier.rglob("*") if p.name.endswith((".old", ".tmp"))]


def test_a_directory_in_the_way_of_a_staged_file_is_one_error_and_no_change(earlier):
    (earlier / "x.png").mkdir()
    before = _files(earlier)
    with pytest.raises(OutputError, match=r"x\.png.*a directory is in the way"):
        with atomic.output_set(earlier) as outputs:
            _write(outputs, {"a.txt": "new a", "x.png": "png"})
    assert _files(earlier) == before
    # A directory where a file of the command's names goes: refused before the block runs.
    with pytest.raises(OutputError, match=r"x\.png"), atomic.output_set(earlier, ("x.png",)):
        pytest.fail("the block ran")


def test_a_file_in_the_way_of_the_directory_or_a_subdirectory(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="not a directory"), atomic.output_set(tmp_path / "f"):
        pytest.fail("the block ran")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "sub").write_text("a file where a directory goes")
    with pytest.raises(OutputError), atomic.output_set(tmp_path / "d") as outputs:
        _write(outputs, {"ok.txt": "x", "sub/b.txt": "y"})
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["sub"]


@pytest.mark.parametrize(
    "manifest",
    [
        '["../outside.txt"]',  # would delete a file outside the directory
        '["sub/../../outside.txt"]',
        "[{}]".format(json.dumps(str(Path("/tmp") / "outside.txt"))),  # absolute
        '{"a.txt": 1}',
        "[1, 2]",
        '["a\\u0000b"]',
        "null",
        "not json",
        b"\xff\xfe[]",
        "[" + '"a",' * (atomic.MANIFEST_BYTES // 4) + '"a"]',  # larger than the bound
    ],
)
def test_a_hostile_manifest_is_refused_and_deletes_nothing(tmp_path, manifest):
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "outside.txt").write_text("keep me")
    (out / "a.txt").write_text("old")
    path = out / atomic.MANIFEST
    path.write_bytes(manifest if isinstance(manifest, bytes) else manifest.encode())
    with pytest.raises(OutputError, match="remove it to go on") as err:
        with atomic.output_set(out):
            pytest.fail("the block ran")
    assert len(str(err.value).splitlines()) == 1
    assert (tmp_path / "outside.txt").read_text() == "keep me"
    assert (out / "a.txt").read_text() == "old"


def test_kept_files_stay_as_they_are_in_the_new_set(earlier):
    stamp = (earlier / "sub" / "b.txt").stat().st_mtime_ns
    with atomic.output_set(earlier) as outputs:
        outputs.keep("sub/b.txt")
        _write(outputs, {"a.txt": "new a"})
        with pytest.raises(OutputError, match="not a file"):
            outputs.keep("../notes.txt")
    assert (earlier / "sub" / "b.txt").stat().st_mtime_ns == stamp
    assert json.loads((earlier / atomic.MANIFEST).read_text()) == ["a.txt", "sub/b.txt"]


def test_a_file_set_is_replaced_whole_or_not_at_all(tmp_path, monkeypatch):
    a, b = tmp_path / "x" / "a.urdf", tmp_path / "y" / "b.json"
    with atomic.file_set([a, b]) as (ta, tb):
        ta.write_text("a1")
        tb.write_text("b1")
    with pytest.raises(RuntimeError), atomic.file_set([a, b]) as (ta, tb):
        ta.write_text("a2")
        raise RuntimeError("interrupted after the first file")
    assert (a.read_text(), b.read_text()) == ("a1", "b1")
    real = os.replace
    monkeypatch.setattr(atomic.os, "replace", lambda s, d: real(s, d) if d == a else 1 / 0)
    with pytest.raises(ZeroDivisionError), atomic.file_set([a, b]) as (ta, tb):
        ta.write_text("a3")
        tb.write_text("b3")
    monkeypatch.setattr(atomic.os, "replace", real)
    assert (a.read_text(), b.read_text()) == ("a1", "b1")
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["a.urdf", "b.json"]
    b.unlink()
    b.mkdir()
    with pytest.raises(OutputError, match="in the way"), atomic.file_set([a, b]):
        pytest.fail("the block ran")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_or_device_in_the_way_is_refused_not_replaced(tmp_path):
    # A rename onto a FIFO or a device node (say -o /dev/null) would put a regular file in
    # its place; a link to one is refused too.
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    (tmp_path / "link").symlink_to(fifo)
    for target in (fifo, tmp_path / "link"):
        with pytest.raises(OutputError, match="not a regular file"):
            atomic.write_text(target, "x")
        with pytest.raises(OutputError, match="not a regular file"), atomic.file_set([target]):
            pytest.fail("the block ran")
    with pytest.raises(OutputError, match="not a regular file"):
        with atomic.output_set(tmp_path) as outputs:
            _write(outputs, {"pipe": "x"})
    assert fifo.is_fifo() and (tmp_path / "link").is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "pipe"]


def test_a_file_set_naming_one_file_twice_is_refused(tmp_path):
    a = tmp_path / "a.urdf"
    a.write_text("earlier")
    for twice in ([a, a], [a, tmp_path / "sub" / ".." / "a.urdf"]):
        with pytest.raises(OutputError, match="twice"), atomic.file_set(twice):
            pytest.fail("the block ran")
    assert a.read_text() == "earlier" and not (tmp_path / "sub").exists()


def test_the_paper_arms_urdfs_are_written_both_or_neither(tmp_path, monkeypatch):
    paths = paper_arms.write_arm_urdfs(tmp_path)
    before = _files(tmp_path)
    calls = []
    real = paper_arms.arm_urdf_string

    def second_fails(variant):
        calls.append(variant)
        if len(calls) == 2:
            raise MemoryError
        return real(variant)

    monkeypatch.setattr(paper_arms, "arm_urdf_string", second_fails)
    with pytest.raises(MemoryError):
        paper_arms.write_arm_urdfs(tmp_path)
    assert _files(tmp_path) == before and [p.name for p in paths] == ["8dof_nominal.urdf",
                                                                      "8dof_exact.urdf"]  # fmt: skip


CALIBRATE = ["calibrate", "--robot", "paper", "--excite", "30", "--quiet", "--tolerance", "1"]


def test_calibrate_output_and_save_are_one_set(tmp_path, capsys, monkeypatch):
    urdf, saved = tmp_path / "cal.urdf", tmp_path / "cal.json"
    assert run_cli([*CALIBRATE, "-o", urdf, "--save", saved], capsys)[0] == 0
    before = _files(tmp_path)
    # --save's target a directory: refused before the calibration, -o untouched.
    assert_bad_input([*CALIBRATE, "-o", urdf, "--save", tmp_path], capsys, "directory")
    from fpik_pin.calibration import CalibrationResult

    def full_disk(self, path):
        raise OutputError(f"cannot write {str(path)!r}: No space left on device")

    monkeypatch.setattr(CalibrationResult, "save", full_disk)
    assert_bad_input([*CALIBRATE, "--excite-seed", "3", "-o", urdf, "--save", saved], capsys,
                     "No space left")  # fmt: skip
    assert _files(tmp_path) == before


def test_calibrate_output_and_save_naming_one_file_is_bad_input(tmp_path, capsys):
    # Else the JSON result would replace the URDF just written, and exit 0.
    same = tmp_path / "cal.out"
    assert_bad_input([*CALIBRATE, "-o", same, "--save", same], capsys, "twice", "cal.out")
    assert not same.exists()


def test_the_calibration_study_interrupted_after_its_first_figure(tmp_path, monkeypatch):
    from fpik_pin.experiments import calibration_runs as runs
    from fpik_pin.experiments import calibration_study

    out = tmp_path / "study"
    out.mkdir()
    (out / "calibration.md").write_text("the earlier report")
    (out / atomic.MANIFEST).write_text('["calibration.md", "calibration_noise_panda.png"]')
    (out / "calibration_noise_panda.png").write_text("the earlier figure")
    before = _files(out)
    calls = []
    real = runs.simulated_calibration

    def second_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # after the paper arm's calibration and its residual figure
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(runs, "simulated_calibration", second_fails)
    with pytest.raises(KeyboardInterrupt):
        calibration_study.run_study(out, quick=True)
    assert _files(out) == before
