"""The argument types of ``trajtrack``'s parser (:mod:`trajtrack.cli_parser`), which refuse a
bad value in :mod:`trajtrack.validation`'s words, and the output flags several commands share."""

from __future__ import annotations

import argparse
from typing import Any

from .errors import ConfigError


def address(text: str) -> str:
    """An argparse type: a Ray address, not blank (its form is checked by cluster.connect)."""
    from .validation import shown

    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, ray://HOST:PORT or auto, got {shown(text)}")
    return text


def integer(least: int, most: int):
    """An argparse type: an integer from ``least`` to ``most``, refused in validation's words."""
    def parse(text: str) -> int:
        from .validation import integer as check

        try:
            value: Any = int(text)
        except ValueError:
            value = text
        try:
            return check("", value, least, most)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(exc.problem) from None
    return parse


def add_quiet(p: argparse.ArgumentParser) -> None:
    """--quiet: no progress bars, no summary."""
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress bars and no summary: print only the final 'wrote' line (and errors)")


def add_figure_flags(p: argparse.ArgumentParser, study: bool = False) -> None:
    """--format, --dpi and --quiet; for a study also --show-seed and --gif (the formats and
    the default dpi: trajtrack.plots.FORMATS and DPI, not imported here to keep --help fast)."""
    from .validation import MOST_SEED

    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="file format of the figures (default: png; report.html embeds PNG or SVG)")
    p.add_argument("--dpi", type=integer(50, 1200), default=200, metavar="N",
                   help="resolution of the figures, dots per inch (default: 200)")
    if study:
        p.add_argument("--show-seed", type=integer(0, MOST_SEED), default=None, metavar="N",
                       help="the seed whose runs the trajectory figure, the viewer of report.html and --gif show "
                            "(default: the first seed)")
        p.add_argument("--gif", action="store_true",
                       help="also write an animation of every controller on that seed together (800 px)")
    add_quiet(p)
