"""Atomic file output: write to a unique temporary file next to the target, then rename.

A command's set of outputs (``fpik track --out``, ``fpik paper --out``, ...) is staged in a
hidden directory and then replaces the earlier set as a whole (:func:`output_set`); files in
several places (``fpik calibrate -o X --save Y``) are replaced together (:func:`file_set`).

A run that fails half way never leaves half a file: the target is either the old file, or the
complete new one, and the temporary file is removed on failure. Each write gets its own
temporary name (``.<name>.<random>.tmp`` in the target's directory), so concurrent writers of
one path never share a temporary file, and a reader sees one complete version or another.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import tempfile
from collections.abc import Collection, Iterable, Iterator
from pathlib import Path, PurePosixPath

from fpik_pin import checks
from fpik_pin.exceptions import OutputError


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def check_target(path: Path) -> None:
    """Raises :class:`OutputError` when ``path`` cannot become a file.

    That is when a directory is there, or anything else that is not a regular file (a device
    such as ``/dev/null``, a FIFO, a socket, or a link to one): the rename would replace it.
    """
    if path.is_dir():
        raise OutputError(f"cannot write {str(path)!r}: a directory is in the way")
    if path.exists() and not path.is_file():
        raise OutputError(
            f"cannot write {str(path)!r}: it is not a regular file (a device, FIFO or socket); "
            "name a file to write"
        )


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


#: The record of an output set's files in its directory (a JSON list of relative names).
MANIFEST = ".fpik-outputs.json"
#: The largest manifest read [bytes] (a set of 10^4 names is about 300 kB).
MANIFEST_BYTES = 4 << 20


def _backup(path: Path) -> Path:
    """A second name for the file ``path`` (a hard link, or a copy where links fail)."""
    for _ in range(100):
        bak = path.with_name(f".{path.name}.{secrets.token_hex(6)}.old")
        try:
            os.link(path, bak, follow_symlinks=False)
        except FileExistsError:
            continue
        except OSError:
            shutil.copy2(path, bak, follow_symlinks=False)
        return bak
    raise FileExistsError(f"no free backup name beside {path}")


def _replace_all(pairs: list[tuple[Path, Path]], stale: Iterable[Path]) -> None:
    """Moves each staged file onto its target and removes ``stale``: all of it, or none.

    The earlier files get a second name first; when any step fails (an ``OSError``, a
    ``KeyboardInterrupt``), the targets already replaced or removed get their earlier files
    back, and the exception goes on (an ``OSError`` as :class:`OutputError`).
    """
    stale = [p for p in stale if p.is_file() or p.is_symlink()]
    backups: dict[Path, Path] = {}
    touched: list[Path] = []
    target = None
    try:
        for target in [dst for _, dst in pairs] + stale:
            if target.is_file() or target.is_symlink():
                backups[target] = _backup(target)
        for src, target in pairs:
            check_target(target)
            target.parent.mkdir(parents=True, exist_ok=True)
            touched.append(target)
            os.replace(src, target)
        for target in stale:
            touched.append(target)
            target.unlink()
    except BaseException as exc:
        for path in reversed(touched):  # best effort: the first failure is the one raised
            with contextlib.suppress(Exception):
                if path in backups:
                    os.replace(backups[path], path)  # a no-op where both are one file still
                else:
                    path.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"cannot write {str(target)!r}: {_reason(exc)}") from exc
        raise
    finally:
        for bak in backups.values():
            with contextlib.suppress(OSError):
                bak.unlink(missing_ok=True)


def _is_own_name(name: object) -> bool:
    """A relative name inside the directory: no absolute path, no ``..``, not the manifest."""
    if not isinstance(name, str) or not name or "\\" in name or "\x00" in name:
        return False
    parts = PurePosixPath(name).parts
    return (
        bool(parts)
        and not PurePosixPath(name).is_absolute()
        and all(p not in ("", ".", "..") for p in parts)
        and name != MANIFEST
    )


def _recorded(directory: Path) -> set[str]:
    """The names an earlier output set recorded in ``directory`` (none without a manifest).

    Raises:
        OutputError: The manifest is not a readable JSON list of relative names (it is never
            trusted to name a file outside ``directory``).
    """
    path = directory / MANIFEST
    if not (path.exists() or path.is_symlink()):
        return set()
    bad = f"{str(path)!r} (the list of an earlier run's outputs)"
    try:
        with path.open("rb") as fh:
            data = fh.read(MANIFEST_BYTES + 1)
        names = json.loads(data.decode("utf-8")) if len(data) <= MANIFEST_BYTES else None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise OutputError(f"cannot read {bad}: {exc}; remove it to go on") from exc
    if not isinstance(names, list) or not all(_is_own_name(n) for n in names):
        raise OutputError(f"{bad} is not a list of relative file names; remove it to go on")
    return set(names)


class OutputSet:
    """The staging area of :func:`output_set`: write each output at ``stage / name``.

    Attributes:
        directory: Where the set goes.
        stage: The hidden staging directory inside ``directory``.
    """

    def __init__(self, directory: Path, stage: Path) -> None:
        self.directory = directory
        self.stage = stage
        self.kept: set[str] = set()

    def __truediv__(self, name: str) -> Path:
        return self.stage / name

    def path(self, name: str) -> Path:
        """``stage / name`` with its parent directories made."""
        path = self.stage / name
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def keep(self, name: str) -> None:
        """Keeps the earlier file ``name`` as it is, as part of the new set.

        Raises:
            OutputError: There is no such file in ``directory``.
        """
        if not _is_own_name(name) or not (self.directory / name).is_file():
            raise OutputError(f"cannot keep {str(self.directory / name)!r}: not a file")
        self.kept.add(name)


def _staged_names(stage: Path) -> set[str]:
    return {
        p.relative_to(stage).as_posix() for p in stage.rglob("*") if p.is_file() or p.is_symlink()
    }


def _prune(directory: Path, names: Iterable[str]) -> None:
    """Removes the now-empty subdirectories that held ``names`` (deepest first)."""
    parents = {directory / q for n in names for q in PurePosixPath(n).parents if str(q) != "."}
    for sub in sorted(parents, key=lambda p: len(p.parts), reverse=True):
        with contextlib.suppress(OSError):
            sub.rmdir()  # only when empty


@contextlib.contextmanager
def output_set(directory: str | Path, names: Collection[str] = ()) -> Iterator[OutputSet]:
    """A command's set of output files, replaced as a whole in ``directory``.

    The block writes its files into the yielded :class:`OutputSet` (``outputs / "result.npz"``,
    ``outputs.path("results/S1.npz")``; relative names may have subdirectories), a fresh
    hidden directory inside ``directory``. When the block succeeds, the new files replace the
    earlier set: each replaces its namesake, and every file of the earlier set that this run
    did not write is removed. The earlier set is what the earlier run recorded
    (:data:`MANIFEST`) and ``names``, the files the command may write; files of other names are
    left alone. The replacement is all or nothing: when a step of it fails, the earlier files
    are put back. When the block fails (an exception, Ctrl-C), ``directory`` is unchanged (and
    removed again if this call made it and it is empty).

    So a reader of ``directory`` finds the earlier run's complete set or this run's, never a
    mix (a process killed during the final renames, a matter of milliseconds, is the
    exception).

    Raises:
        OutputError: ``directory`` is a file or cannot be created, a directory stands where one
            of ``names`` should go (checked before the block runs), the manifest of the earlier
            set is unreadable, or the replacement fails.
    """
    directory = checks.path("output directory", directory, OutputError)
    if directory.exists() and not directory.is_dir():
        raise OutputError(f"output directory {str(directory)!r} exists and is not a directory")
    for name in names:
        check_target(directory / name)
    made = not directory.exists()
    earlier = _recorded(directory) if not made else set()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".fpik-out-", dir=directory))
    except OSError as exc:
        raise OutputError(
            f"output directory {str(directory)!r} cannot be created: {_reason(exc)}"
        ) from exc
    outputs = OutputSet(directory, stage)
    ok = False
    try:
        yield outputs
        written = _staged_names(stage) - {MANIFEST}
        new = written | outputs.kept
        for name in sorted(new):
            check_target(directory / name)
        stale = sorted((earlier | set(names)) - new)
        manifest = stage / MANIFEST
        manifest.write_text(json.dumps(sorted(new), indent=0) + "\n", encoding="utf-8")
        pairs = [(stage / n, directory / n) for n in sorted(written)]
        _replace_all([*pairs, (manifest, directory / MANIFEST)], [directory / n for n in stale])
        _prune(directory, stale)
        ok = True
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"cannot write into {str(directory)!r}: {_reason(exc)}") from exc
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if made and not ok:
            with contextlib.suppress(OSError):
                directory.rmdir()


@contextlib.contextmanager
def file_set(paths: Iterable[str | Path]) -> Iterator[list[Path]]:
    """Several files, anywhere, replaced together: yields one temporary path per target.

    When the block succeeds, every target gets its new file (all or none: see
    :func:`output_set`); when it fails, no target changes and the temporary files are removed.

    Raises:
        OutputError: A target cannot be a file or two name the same file (checked before
            the block runs), or the replacement fails.
    """
    targets = [checks.path("output path", p, OutputError) for p in paths]
    seen: dict[Path, Path] = {}
    for target in targets:
        check_target(target)
        key = target.resolve()
        if key in seen:  # the second file would replace the first
            raise OutputError(
                f"{str(seen[key])!r} and {str(target)!r} name the same file twice; give each "
                "output its own file"
            )
        seen[key] = target
    tmps: list[Path] = []
    try:
        for target in targets:
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                tmps.append(_fresh_file(target))
            except OSError as exc:
                raise OutputError(f"cannot write {str(target)!r}: {_reason(exc)}") from exc
        yield tmps
        _replace_all(list(zip(tmps, targets, strict=True)), ())
    finally:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)


__all__ = [
    "MANIFEST",
    "OutputSet",
    "atomic_path",
    "check_target",
    "file_set",
    "output_set",
    "write_text",
]
