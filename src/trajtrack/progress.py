"""The one progress bar (tqdm), used by the simulator, the GPI solve, studies and tuning."""

from __future__ import annotations

from typing import Any


def bar(total: int, desc: str, unit: str, enabled: bool = True, **options: Any):
    """A tqdm bar on stderr, drawn only where ``enabled`` and stderr is a terminal (piped
    or redirected, it draws nothing, so a log gets no carriage returns); otherwise one that
    draws nothing (same methods)."""
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=None if enabled else True, **options)
