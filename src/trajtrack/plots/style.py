"""What every figure shares: one fixed colour per controller, the reference's line, the
markers with their legend entries, and saving a figure as PNG, PDF or SVG."""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Any, Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ..fileio import atomic_write  # noqa: E402

FORMATS = ("png", "pdf", "svg")
DPI = 200   # dots per inch of saved figures (a 6.4 in trajectory figure: 1280 px)

# The built-in controllers' colours, the same in every figure; any other name takes one of
# PALETTE (which avoids these) by a stable hash of the name (see colors).
FIXED_COLORS = {"simple": "#ff7f0e", "cec": "#1f77b4", "gpi": "#2ca02c", "hybrid": "#d62728"}
PALETTE = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#393b79", "#637939", "#e7ba52", "#7b4173")

# The reference: a thin dashed black line with small dots, drawn above the paths.
REFERENCE = {"color": "k", "ls": (0, (4, 2)), "lw": 0.8, "marker": ".", "ms": 2.5, "alpha": 0.9, "zorder": 8}

# How each marker kind looks (its legend entry is drawn in black and white).
MARKERS: dict[str, dict[str, Any]] = {
    "start": {"marker": ">", "ms": 8, "mfc": "white", "mec": "k", "label": "start"},
    "end": {"marker": ">", "ms": 8, "mfc": "0.4", "mec": "k", "label": "end"},
    "collision": {"marker": "X", "ms": 9, "mfc": "0.4", "mec": "k", "mew": 0.8,
                  "label": "collision (sample in an obstacle)"},
    "exit": {"marker": "x", "ms": 9, "mew": 2.2, "color": "0.2", "label": "leaves the workspace"},
}
BODY_ALPHA = 0.12   # the robot's body drawn along a path


def _slot(name: str) -> int:
    """The PALETTE entry of ``name`` by the SHA-1 of its text (the same in every process)."""
    return int.from_bytes(hashlib.sha1(name.encode("utf-8")).digest()[:4], "big") % len(PALETTE)


def colors(names: Iterable[str]) -> dict[str, str]:
    """The colour of each controller (or variant) name of one figure or study: FIXED_COLORS
    for the built-ins, else the PALETTE entry its hash picks; where two names of the set
    pick the same entry, the later name in sorted order takes the next free one. So a name
    has the same colour in every figure of a study, and across studies unless it meets
    such a clash."""
    out = {n: FIXED_COLORS[n] for n in names if n in FIXED_COLORS}
    taken: set[int] = set()
    for name in sorted(set(names) - set(out)):
        slot = _slot(name)
        for step in range(len(PALETTE)):
            if (slot + step) % len(PALETTE) not in taken:
                slot = (slot + step) % len(PALETTE)
                break
        taken.add(slot)
        out[name] = PALETTE[slot]
    return out


def color_of(name: str) -> str:
    """The colour of one controller (or variant) name (see :func:`colors`)."""
    return colors([name])[name]


def legend_handles(kinds: Iterable[str], reference: bool = True) -> list:
    """Legend entries for the reference and each marker kind of ``kinds`` ("start", "end",
    "collision", "exit", "body"), in that order."""
    kinds = set(kinds)
    out = [Line2D([], [], **{k: v for k, v in REFERENCE.items() if k != "zorder"}, label="reference")] if reference else []
    for kind in ("start", "end"):
        if kind in kinds:
            out.append(Line2D([], [], ls="none", **MARKERS[kind]))
    if "body" in kinds:
        out.append(Line2D([], [], ls="none", marker="o", ms=11, mfc=(0.1, 0.1, 0.1, 2 * BODY_ALPHA), mec="none",
                          label="robot body (every few steps)"))
    for kind in ("collision", "exit"):
        if kind in kinds:
            out.append(Line2D([], [], ls="none", **MARKERS[kind]))
    return out


def render(fig: plt.Figure, fmt: str = "png", dpi: int = DPI) -> bytes:
    """``fig`` as the bytes of a PNG, PDF (fonts embedded as TrueType) or SVG file."""
    buf = io.BytesIO()
    with plt.rc_context({"pdf.fonttype": 42, "svg.hashsalt": "trajtrack"}):
        fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight", metadata=_metadata(fmt))
    return buf.getvalue()


def _metadata(fmt: str) -> dict[str, Any]:
    """No creation date in a PDF or SVG, so that the same figure gives the same file."""
    return {"CreationDate": None} if fmt == "pdf" else {"Date": None} if fmt == "svg" else {}


def save_figure(fig: plt.Figure, path: str | Path, fmt: str | None = None, dpi: int = DPI) -> Path:
    """Save ``fig`` at ``path`` (whole or not at all) as ``fmt`` (default: the path's suffix,
    else PNG) at ``dpi``, and close it."""
    suffix = Path(path).suffix.lstrip(".").lower()
    fmt = fmt or (suffix if suffix in FORMATS else "png")
    try:
        atomic_write(path, render(fig, fmt, dpi))
    finally:
        plt.close(fig)
    return Path(path)
