"""The one progress bar (tqdm), used by the simulator, the GPI solve, studies and tuning."""

from __future__ import annotations

from typing import Any


def bar(total: int, desc: str, unit: str, enabled: bool = True, **options: Any):
    """A tqdm bar on stderr; with ``enabled`` False, one that draws nothing (same methods)."""
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=not enabled, **options)
