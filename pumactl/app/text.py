"""Numbers as the terminal and the markdown reports print them."""

from __future__ import annotations

import math


def figure(x: float | None, digits: int) -> str:
    """``x`` to ``digits`` significant figures, or "-" when there is no number (None, NaN
    or infinite): one spelling for every report's tables."""
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"
