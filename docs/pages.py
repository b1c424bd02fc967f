"""What the page generators share: write the page, or with ``--check`` say whether the
committed one is current (exit status 1 when it is not)."""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_page(page: Path, text: str, description: str, argv: list[str] | None = None) -> int:
    """``text`` into ``page`` (folders made), or with ``--check`` compare it; the exit status."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is out of date")
    args = parser.parse_args(argv)
    name = page.relative_to(ROOT)
    if args.check:
        if not page.is_file() or page.read_text(encoding="utf-8") != text:
            print(f"{name} is out of date: run make docs", flush=True)
            return 1
        return 0
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(text, encoding="utf-8")
    print(f"wrote {name}")
    return 0
