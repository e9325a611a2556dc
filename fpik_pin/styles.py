"""One fixed line style per solver across every figure, grouped by family.

The paper's FPI is always the most visible line (black, thick, on top). Members of a family
share a hue family and differ by dash pattern; a name this table does not know (a solver added
later) gets a fallback style with markers, distinct from every known style and fixed by its
name, so it too looks the same in every figure.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: Families in legend order and their members (labels of the comparison).
FAMILIES: dict[str, tuple[str, ...]] = {
    "paper FPI and its variants": ("fpi", "fpi-task", "fpi-off", "fpi-auto-R"),
    "inversion-free improvement (ours)": ("fpi-krylov",),
    "inversion-based": ("pinv", "dls", "dls-adaptive", "svd"),
    "adaptive (learn the model)": ("broyden", "secant"),
    "references": ("jt", "oracle", "open-loop"),
}
OTHER_FAMILY = "other solvers"
PAPER_FPI = "fpi"

_KNOWN: dict[str, dict[str, Any]] = {
    "fpi": {"color": "black", "linestyle": "-", "linewidth": 2.8, "zorder": 10},
    "fpi-task": {"color": "0.40", "linestyle": "--", "linewidth": 1.4},
    "fpi-off": {"color": "0.40", "linestyle": ":", "linewidth": 1.8},
    "fpi-auto-R": {"color": "0.62", "linestyle": "-.", "linewidth": 1.4},
    "fpi-krylov": {"color": "tab:purple", "linestyle": "-", "linewidth": 1.5},
    "pinv": {"color": "tab:blue", "linestyle": "-", "linewidth": 1.5},
    "dls": {"color": "tab:cyan", "linestyle": "--", "linewidth": 1.5},
    "dls-adaptive": {"color": "tab:green", "linestyle": "-.", "linewidth": 1.5},
    "svd": {"color": "navy", "linestyle": ":", "linewidth": 2.0},
    "broyden": {"color": "tab:red", "linestyle": "-", "linewidth": 1.5},
    "secant": {"color": "tab:orange", "linestyle": "-", "linewidth": 2.0},
    "jt": {"color": "tab:brown", "linestyle": "--", "linewidth": 1.5},
    "oracle": {"color": "goldenrod", "linestyle": "--", "linewidth": 1.5},
    "open-loop": {"color": "tab:pink", "linestyle": ":", "linewidth": 2.0},
}
_FALLBACK_COLORS = ("magenta", "teal", "olive", "lime", "slateblue", "maroon")
_FALLBACK_MARKERS = ("o", "s", "^", "D", "v", "P")
#: Solvers named first when curves coincide ("svd (= pinv)").
_REFERENCE_ORDER = ("fpi", "pinv", "dls", "oracle", "jt", "broyden")


def family(label: str) -> str:
    """The family a solver label belongs to (:data:`OTHER_FAMILY` if unknown)."""
    for name, members in FAMILIES.items():
        if label in members:
            return name
    return OTHER_FAMILY


def style(label: str) -> dict[str, Any]:
    """Matplotlib line keywords of a solver; the same in every figure."""
    if label in _KNOWN:
        return dict(_KNOWN[label])
    h = zlib.crc32(label.encode())
    return {
        "color": _FALLBACK_COLORS[h % len(_FALLBACK_COLORS)],
        "linestyle": "-",
        "linewidth": 1.5,
        "marker": _FALLBACK_MARKERS[(h // len(_FALLBACK_COLORS)) % len(_FALLBACK_MARKERS)],
        "markevery": 0.08,
        "markersize": 5,
    }


#: Lines of figures that are not about solvers: colour and dash cycle independently.
_INDEXED_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
_INDEXED_DASHES = ("-", "--", ":", "-.")


def indexed(i: int) -> dict[str, Any]:
    """A distinct line style for the i-th curve of a figure that is not about solvers."""
    return {
        "color": _INDEXED_COLORS[i % len(_INDEXED_COLORS)],
        "linestyle": _INDEXED_DASHES[(i // len(_INDEXED_COLORS) + i) % len(_INDEXED_DASHES)],
    }


def group(labels: Sequence[str]) -> dict[str, list[str]]:
    """Labels by family, families in legend order (empty ones left out)."""
    out: dict[str, list[str]] = {}
    for name in [*FAMILIES, OTHER_FAMILY]:
        members = [lab for lab in labels if family(lab) == name]
        if members:
            out[name] = members
    return out


#: Curves "coincide" when this fraction of their points agree within the relative tolerance
#: (a few points of rounding noise near the floor do not make two curves distinguishable).
COINCIDENT_FRACTION = 0.99


def coincident(curves: Mapping[str, np.ndarray], rtol: float = 1e-2) -> dict[str, str]:
    """Maps a label to the label its curve coincides with (equal within ``rtol`` nearly everywhere).

    The reference of each group is the first of :data:`_REFERENCE_ORDER`, else the first
    given. Compared on the drawn values (after any floor), so two curves a reader cannot
    tell apart are marked; "nearly everywhere" is :data:`COINCIDENT_FRACTION` of the points.
    """
    labels = list(curves)
    rank = {
        lab: (_REFERENCE_ORDER.index(lab) if lab in _REFERENCE_ORDER else 99, i)
        for i, lab in enumerate(labels)
    }
    ordered = sorted(labels, key=rank.__getitem__)
    same: dict[str, str] = {}
    for i, a in enumerate(ordered):
        if a in same:
            continue
        for b in ordered[i + 1 :]:
            ya, yb = np.asarray(curves[a], float), np.asarray(curves[b], float)
            if b in same or ya.shape != yb.shape or not ya.size:
                continue
            close = np.isclose(ya, yb, rtol=rtol, atol=0, equal_nan=True)
            if np.mean(close) >= COINCIDENT_FRACTION:
                same[b] = a
    return same


def legend_label(label: str, same: Mapping[str, str]) -> str:
    """``label``, or ``"label (= other)"`` when its curve coincides with another's."""
    return f"{label} (= {same[label]})" if label in same else label


def floor_note(values: Sequence[np.ndarray], floor: float) -> str | None:
    """The axis note for a log-axis floor, when some value lies below it (else None)."""
    below = any(np.any(np.asarray(v, float) < floor) for v in values if len(v))
    return f"values below {floor:g} drawn at {floor:g}" if below else None


__all__ = [
    "FAMILIES",
    "OTHER_FAMILY",
    "PAPER_FPI",
    "coincident",
    "family",
    "floor_note",
    "group",
    "legend_label",
    "style",
]
