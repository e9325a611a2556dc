"""Atomic file output: write to a unique temporary file next to the target, then rename.

A set of outputs (``fpik track --out``) is staged in a hidden directory and then replaces the
earlier set as a whole (:func:`output_set`).

A run that fails half way never leaves half a file: the target is either the old file, or the
complete new one, and the temporary file is removed on failure. Each write gets its own
temporary name (``.<name>.<random>.tmp`` in the target's directory), so concurrent writers of
one path never share a temporary file, and a reader sees one complete version or another.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import tempfile
from collections.abc import Collection, Iterator
from pathlib import Path

from fpik_pin import checks
from fpik_pin.exceptions import OutputError


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def check_target(path: Path) -> None:
    """Raises :class:`OutputError` when ``path`` cannot become a file (a directory is there)."""
    if path.is_dir():
        raise OutputError(f"cannot write {str(path)!r}: a directory is in the way")


def _fresh_file(path: Path) -> Path:
    """Creates a new empty file beside ``path`` under an unused random name."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            # O_EXCL: never someone else's file; mode 0o666 minus the umask, like open().
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(f"no free temporary name beside {path}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yields a fresh temporary path to write; renames it onto ``path`` when the block succeeds.

    The parent directory is created if needed.

    Raises:
        OutputError: The parent cannot be created (a file in the way, no permission), a
            directory is where the file should go, or the rename fails.
    """
    path = checks.path("output path", path)
    check_target(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _fresh_file(path)
    except OSError as exc:
        raise OutputError(f"cannot write {str(path)!r}: {_reason(exc)}") from exc
    try:
        yield tmp
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise OutputError(f"cannot write {str(path)!r}: {_reason(exc)}") from exc
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> Path:
    """Writes UTF-8 text to ``path`` atomically; returns the path.

    Raises:
        OutputError: See :func:`atomic_path`; also when the text cannot be written.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        try:
            tmp.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"cannot write {str(path)!r}: {_reason(exc)}") from exc
    return path


@contextlib.contextmanager
def output_set(directory: str | Path, names: Collection[str]) -> Iterator[Path]:
    """A command's set of output files, replaced as a whole in ``directory``.

    The block writes its files (by their names in ``names``) into the yielded staging
    directory, a fresh hidden directory inside ``directory``. When the block succeeds, each file
    written there replaces its namesake, and every file of ``names`` that this run did not write
    (left from an earlier run, e.g. a plot now skipped) is removed: ``directory`` then holds
    exactly this run's set, and files of other names are left alone. When the block fails,
    ``directory`` is unchanged and the staging directory is removed.

    Raises:
        OutputError: ``directory`` is a file or cannot be created, or a directory stands
            where one of ``names`` should go (checked before the block runs).
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise OutputError(f"output directory {str(directory)!r} exists and is not a directory")
    for name in names:
        check_target(directory / name)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".fpik-out-", dir=directory))
    except OSError as exc:
        raise OutputError(
            f"output directory {str(directory)!r} cannot be created: {_reason(exc)}"
        ) from exc
    try:
        yield staging
        written = {p.name for p in staging.iterdir()}
        try:
            for name in names:
                if name in written:
                    os.replace(staging / name, directory / name)
                else:
                    (directory / name).unlink(missing_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write {str(directory / name)!r}: {_reason(exc)}") from exc
    finally:
        shutil.rmtree(staging, ignore_errors=True)


__all__ = ["atomic_path", "check_target", "output_set", "write_text"]
