"""Result files that cannot be trusted, and file output under faults and concurrency.

Issue 17 groups 2 and 3: ``TrackResult.load`` checks every member (dtype, shape, cross-lengths,
metadata types) and bounds the uncompressed size before reading; every write goes through a
unique temporary file; ``fpik track --out`` replaces its output set as a whole.
"""

from __future__ import annotations

import json
import re
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin import atomic
from fpik_pin.cli import main
from fpik_pin.exceptions import OutputError, ResultFileError
from tests.helpers import Q0, scenario1_targets

#: Threads writing (and reading) one result path in the concurrency test, and its rounds.
WRITERS = 4
READERS = 4
SAVES_PER_WRITER = 8
ROUNDS = 3


@pytest.fixture(scope="module")
def result() -> fp.TrackResult:
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    return fp.track(
        nominal,
        fp.ModelPlant(exact),
        scenario1_targets(nominal, 4),
        Q0,
        fp.FPISolver(),
        fp.Schedule(2, 1, 1),
        record="iterations",
    )


@pytest.fixture(scope="module")
def members(result, tmp_path_factory) -> dict[str, np.ndarray]:
    path = result.save(tmp_path_factory.mktemp("good") / "result.npz")
    with np.load(path) as data:
        return {name: data[name] for name in data.files}


def _with(members, **changes) -> dict[str, np.ndarray]:
    out = dict(members)
    for name, value in changes.items():
        if value is None:
            out.pop(name)
        else:
            out[name] = value
    return out


def _meta(members, **changes) -> np.ndarray:
    meta = json.loads(str(members["meta_json"]))
    meta.update(changes)
    return np.array(json.dumps(meta))


def _corrupt_first_member(path: Path) -> None:
    with zipfile.ZipFile(path) as archive:
        info = archive.infolist()[0]
    raw = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for k in range(start + 4, start + min(info.compress_size, 40)):
        raw[k] ^= 0x5A
    path.write_bytes(bytes(raw))


def _npy_member(archive: zipfile.ZipFile, name: str, shape, data: bytes = b"", chunks: int = 0):
    """A member whose .npy header declares ``shape`` (float64), followed by ``data`` or zeros."""
    with archive.open(name + ".npy", "w", force_zip64=True) as fh:
        header = {"descr": "<f8", "fortran_order": False, "shape": shape}
        np.lib.format.write_array_header_1_0(fh, header)
        fh.write(data)
        zeros = bytes(8 << 20)
        for _ in range(chunks):
            fh.write(zeros)


def _bomb(path: Path, members) -> None:
    """A valid result plus a member of 280 MiB of zeros (the file stays under 1 MB)."""
    np.savez(path, **members)
    chunks = 35
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        _npy_member(archive, "diag_zeros", ((chunks * (8 << 20)) // 8,), chunks=chunks)


def _lying_header(path: Path, members) -> None:
    """A member whose header declares 8e10 bytes and holds 80."""
    np.savez(path, **members)
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as archive:
        _npy_member(archive, "diag_huge", (10**10,), data=bytes(80))


def _foreign_member(path: Path, members) -> None:
    np.savez(path, **members)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("readme.txt", "hello")


CASES = {
    "corrupt-first-member": (lambda p, m: (np.savez_compressed(p, **m), _corrupt_first_member(p)),
                             "unreadable or truncated"),
    "npy-renamed-npz": (lambda p, m: np.save(p.open("wb"), m["q"]), "is a .npy array, not"),
    "meta-list": (lambda p, m: np.savez(p, **_with(m, meta_json=np.array("[]"))),
                  "meta_json must hold a JSON object, got list"),
    "meta-null": (lambda p, m: np.savez(p, **_with(m, meta_json=np.array("null"))),
                  "got NoneType"),
    "meta-not-json": (lambda p, m: np.savez(p, **_with(m, meta_json=np.array("{"))),
                      "meta_json is not valid JSON"),
    "meta-number-array": (lambda p, m: np.savez(p, **_with(m, meta_json=np.zeros(3))),
                          "array 'meta_json' has dtype '<f8'; it must hold a string"),
    "robot-list": (lambda p, m: np.savez(p, **_with(m, meta_json=_meta(m, robot=[1, 2]))),
                   "robot must be an object, got [1, 2]"),
    "robot-nq-text": (lambda p, m: np.savez(p, **_with(m, meta_json=_meta(
        m, robot={"name": "paper_nominal", "nq": "8"}))), "robot nq is '8', but q has 8"),
    "robot-name-number": (lambda p, m: np.savez(p, **_with(m, meta_json=_meta(
        m, robot={"name": 3}))), "robot name must be a string"),
    "warnings-numbers": (lambda p, m: np.savez(p, **_with(m, meta_json=_meta(m, warnings=[1]))),
                         "warnings must be a list of strings"),
    "measurements-negative": (lambda p, m: np.savez(p, **_with(m, meta_json=_meta(
        m, measurements=-1))), "measurements must be >= 0"),
    "status-number": (lambda p, m: np.savez(p, **_with(m, meta_json=_meta(m, status=0))),
                      "status must be a string, got 0"),
    "q-1d": (lambda p, m: np.savez(p, **_with(m, q=m["q"][:, 0])), r"q has shape (4,)"),
    "q-two-rows-s-four": (lambda p, m: np.savez(p, **_with(m, q=m["q"][:2])),
                          "s has shape (4,); expected (2,)"),
    "q0-wrong-length": (lambda p, m: np.savez(p, **_with(m, q0=m["q0"][:3])),
                        "q0 has shape (3,); expected (8,)"),
    "q-nan": (lambda p, m: np.savez(p, **_with(m, q=m["q"] * np.nan)), "q has non-finite"),
    "targets-complex": (lambda p, m: np.savez(p, **_with(m, targets=m["targets"] + 0j)),
                        "array 'targets' has dtype '<c16'"),
    "targets-pickled-objects": (lambda p, m: np.savez(p, **_with(
        m, targets=m["targets"].astype(object))), "dtype '|O'"),
    "iterations-float": (lambda p, m: np.savez(p, **_with(m, iterations=m["iterations"] * 1.0)),
                         "iterations must be integers"),
    "iteration-records-disagree": (lambda p, m: np.savez(p, **_with(
        m, iteration_q=m["iteration_q"][:-1])), "rows, iteration_measured"),
    "diagnostics-lengths-disagree": (lambda p, m: np.savez(p, **_with(
        m, diag_step_norm=m["diag_step_norm"][:-1])), "diagnostics must be 1-D arrays of one"),
    "true-errors-wrong-length": (lambda p, m: np.savez(p, **_with(
        m, true_position_error=np.zeros(3))), "true_position_error has shape (3,)"),
    "member-missing": (lambda p, m: np.savez(p, **_with(m, measured=None)), "missing measured"),
    "member-not-npy": (_foreign_member, "member 'readme.txt' that is not a .npy array"),
    "decompression-bomb": (_bomb, "would expand to 280 MiB; at most 256 MiB"),
    "header-declares-more-than-it-holds": (_lying_header, "declares shape (10000000000,)"),
}  # fmt: skip


@pytest.mark.parametrize("name", list(CASES))
def test_a_bad_result_file_is_one_line(name, members, tmp_path):
    make, match = CASES[name]
    path = tmp_path / "result.npz"
    make(path, members)
    with pytest.raises(ResultFileError, match=re.escape(match)) as info:
        fp.TrackResult.load(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["corrupt-first-member", "q-two-rows-s-four", "robot-list",
                                  "npy-renamed-npz", "decompression-bomb"])  # fmt: skip
def test_fpik_view_refuses_a_bad_result_file(name, members, tmp_path, capfd):
    make, _ = CASES[name]
    path = tmp_path / "result.npz"
    make(path, members)
    code = main(["view", str(path), "--html", str(tmp_path / "page.html")])
    out, err = capfd.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in out + err and not (tmp_path / "page.html").exists()


def test_a_good_file_round_trips_and_the_bound_can_be_set(result, tmp_path):
    path = result.save(tmp_path / "r.npz")
    back = fp.TrackResult.load(path)
    np.testing.assert_array_equal(back.q, result.q)
    np.testing.assert_array_equal(back.iteration_measured, result.iteration_measured)
    assert back.robot == result.robot and back.diagnostics.keys() == result.diagnostics.keys()
    with pytest.raises(ResultFileError, match="would expand to"):
        fp.TrackResult.load(path, max_bytes=1000)
    with pytest.raises(fp.ParameterError, match="max_bytes"):
        fp.TrackResult.load(path, max_bytes=True)
    directory = tmp_path / "dir.npz"
    directory.mkdir()
    with pytest.raises(ResultFileError, match="is not a file"):
        fp.TrackResult.load(directory)


# --- 3. file output ----------------------------------------------------------------------
def _writer(path, errors):
    def write(version):
        try:
            for _ in range(SAVES_PER_WRITER):
                version.save(path)
        except BaseException as exc:
            errors.append(exc)

    return write


def _reader(path, errors, seen, done):
    def read():
        try:
            while not done.is_set():
                seen.append(fp.TrackResult.load(path).wall_time)
        except BaseException as exc:
            errors.append(exc)

    return read


def test_concurrent_writers_and_readers_of_one_result_path(result, tmp_path):
    """Several threads save versions of one result while others load it: every load sees one
    complete version, no save fails, no temporary file is left. Repeated ROUNDS times."""
    path = tmp_path / "shared.npz"
    versions = []
    for w in range(WRITERS):
        version = fp.TrackResult(**{**result.__dict__, "wall_time": float(w)})
        versions.append(version)
    result.save(path)
    for _ in range(ROUNDS):
        errors: list[BaseException] = []
        seen: list[float] = []
        done = threading.Event()
        write, read = _writer(path, errors), _reader(path, errors, seen, done)
        readers = [threading.Thread(target=read) for _ in range(READERS)]
        writers = [threading.Thread(target=write, args=(v,)) for v in versions]
        for t in readers + writers:
            t.start()
        for t in writers:
            t.join()
        done.set()
        for t in readers:
            t.join()
        assert not errors, errors[:3]
        assert seen and set(seen) <= {result.wall_time, *(float(w) for w in range(WRITERS))}
        assert fp.TrackResult.load(path).wall_time in range(WRITERS)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["shared.npz"]


def test_a_directory_in_the_way_is_one_output_error(result, tmp_path):
    (tmp_path / "result.npz").mkdir()
    with pytest.raises(OutputError, match="a directory is in the way"):
        result.save(tmp_path / "result.npz")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="cannot write"):
        atomic.write_text(tmp_path / "file" / "out.txt", "text")
    assert isinstance(OutputError("x"), OSError)  # callers that caught OSError still do


def test_temporary_names_are_unique_and_cleaned_up(tmp_path):
    target = tmp_path / "a.txt"
    with atomic.atomic_path(target) as one, atomic.atomic_path(target) as two:
        assert one != two and one.parent == two.parent == tmp_path
        one.write_text("1")
        two.write_text("2")
    assert target.read_text() == "1" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


QUICK = ["--quiet", "--iters-first", "2", "--first-points", "1", "--iters", "1"]


def _track(out: Path, *extra: str) -> list[str]:
    return ["track", "--robot", "panda", "--trajectory", "line:0.01,0,0", "--duration", "0.003",
            "--out", str(out), "--tol-position", "1", "--tol-orientation", "3", *QUICK,
            *extra]  # fmt: skip


def test_an_output_directory_gets_exactly_the_new_set(tmp_path, capfd):
    out = tmp_path / "run"
    assert main(_track(out, "--perturb-seed", "0")) == 0
    first = {p.name for p in out.iterdir()}
    assert {"result.npz", "metrics.json", "errors.png", "exact.urdf"} <= first
    (out / "notes.txt").write_text("mine")
    assert main(_track(out, "--no-plots")) == 0
    # This run made no plots and no twin: the earlier ones are gone, other files stay.
    assert {p.name for p in out.iterdir()} == {"result.npz", "metrics.json", "joints.csv",
                                               "notes.txt", atomic.MANIFEST}  # fmt: skip
    assert json.loads((out / "metrics.json").read_text())["perturbation"] is None
    capfd.readouterr()


def test_a_failed_run_leaves_the_earlier_set_untouched(tmp_path, monkeypatch, capfd):
    out = tmp_path / "run"
    assert main(_track(out)) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import fpik_pin.plots

    def broken(fig, path, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fpik_pin.plots, "save_png", broken)
    code = main(_track(out, "--perturb-seed", "1"))
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "No space left" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_directory_in_the_way_of_an_output_is_refused_before_the_run(tmp_path, capfd):
    out = tmp_path / "run"
    (out / "joints.csv").mkdir(parents=True)
    code = main(_track(out))
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "joints.csv" in err and "directory is in the way" in err
    assert [p.name for p in out.iterdir()] == ["joints.csv"]
    (tmp_path / "file").write_text("x")
    code = main(_track(tmp_path / "file"))
    err = capfd.readouterr().err
    assert code == 2 and "is not a directory" in err and len(err.strip().splitlines()) == 1
