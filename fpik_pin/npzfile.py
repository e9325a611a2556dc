"""Reading ``.npz`` archives that may be hostile: sizes bounded before reading, dtypes checked.

``numpy.load`` trusts a file: a small archive may hold a member that inflates to gigabytes (or
whose ``.npy`` header declares an enormous shape, allocated before a byte is read), a corrupt
member leaks ``zlib.error``, and a ``.npy`` file renamed ``.npz`` comes back as an array.
:func:`read_arrays` reads the zip directory and each member's ``.npy`` header first, bounds the
total size, accepts only real numeric dtypes (and strings where asked for), and turns every
failure into one exception of the caller's choice with a one-line message.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path

import numpy as np

from fpik_pin.exceptions import FpikError

#: Uncompressed bytes always allowed in one archive.
MIN_BOUND_BYTES = 256 * 2**20
#: Beyond that, at most this many times the archive's size on disk: numeric results compress
#: by a few times at most, a decompression bomb by a thousand.
MAX_EXPANSION = 20

_NUMPY_MAGIC = b"\x93NUMPY"


def size_bound(path: Path) -> int:
    """The uncompressed bytes an archive at ``path`` may hold (see the module constants)."""
    return max(MIN_BOUND_BYTES, MAX_EXPANSION * path.stat().st_size)


def member_names(path: str | Path) -> set[str] | None:
    """The array names (without ``.npy``) of the archive at ``path``, from its zip directory.

    None when it is not a readable zip (:func:`read_arrays` then says why).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            return {name.removesuffix(".npy") for name in archive.namelist()}
    except (OSError, zipfile.BadZipFile, ValueError, RuntimeError, EOFError):
        return None


def read_arrays(
    path: str | Path,
    error: type[FpikError],
    what: str,
    *,
    text: Collection[str] = (),
    max_bytes: int | None = None,
) -> dict[str, np.ndarray]:
    """Every array of the archive at ``path``, by member name (without ``.npy``).

    Args:
        path: The ``.npz`` file (it must exist).
        error: The exception class to raise.
        what: How to name the file in messages (e.g. ``"result file 'run/result.npz'"``).
        text: Members that must be strings (dtype kind ``U``); all others must be real numbers
            (float, int or unsigned; not bool, complex, object or structured).
        max_bytes: The bound on the total uncompressed size (default :func:`size_bound`).

    Raises:
        error: Not a zip archive (a ``.npy`` file is named as such), a member that is not a
            ``.npy`` array, a forbidden dtype, sizes over the bound or disagreeing with the
            header, a corrupt or truncated member.
    """
    path = Path(path)
    try:
        bound = size_bound(path) if max_bytes is None else max_bytes
        with path.open("rb") as fh:
            head = fh.read(len(_NUMPY_MAGIC))
        if head == _NUMPY_MAGIC:
            raise error(f"{what} is a .npy array, not a .npz archive")
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            total = sum(info.file_size for info in infos)
            if total > bound:
                raise error(
                    f"{what} would expand to {total / 2**20:.4g} MiB; at most "
                    f"{bound / 2**20:.4g} MiB allowed for a file of its size"
                )
            out = {}
            for info in infos:
                name = info.filename.removesuffix(".npy")
                if name in out or not info.filename.endswith(".npy"):
                    raise error(f"{what} has a member {info.filename!r} that is not a .npy array")
                out[name] = _read_member(archive, info, name, name in text, error, what)
            return out
    except FpikError:
        raise
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error, NotImplementedError,
            RuntimeError) as exc:  # fmt: skip
        first = (str(exc).splitlines() or [""])[0][:200]
        raise error(
            f"{what} is not a readable .npz (unreadable or truncated): "
            f"{type(exc).__name__}: {first}"
        ) from exc


def _read_member(
    archive: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    name: str,
    is_text: bool,
    error: type[FpikError],
    what: str,
) -> np.ndarray:
    with archive.open(info) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        else:  # 3.0 exists only for structured dtypes, which no fpik_pin file holds
            raise error(f"{what}: array {name!r} has .npy format version {version}")
    kinds = "U" if is_text else "fiu"
    if dtype.kind not in kinds or dtype.fields is not None or dtype.subdtype is not None:
        wanted = "a string" if is_text else "real numbers (float or int)"
        raise error(f"{what}: array {name!r} has dtype {dtype.str!r}; it must hold {wanted}")
    count = 1
    for n in shape:
        count *= n
    if count * dtype.itemsize > info.file_size:
        raise error(
            f"{what}: array {name!r} declares shape {shape}, more data than the member holds"
        )
    with archive.open(info) as fh:
        return np.lib.format.read_array(fh, allow_pickle=False)


__all__ = ["MAX_EXPANSION", "MIN_BOUND_BYTES", "read_arrays", "size_bound"]
