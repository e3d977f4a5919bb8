"""A straight line through a few points by least squares: the ground's slope under and ahead of
the body (the levelling) and along a front leg's landing place (the footing)."""

from __future__ import annotations

from collections.abc import Sequence


def fit_line(xs: Sequence[float], zs: Sequence[float]) -> tuple[float, float, float]:
    """(mean x, mean z, slope dz/dx) of the least-squares line; slope 0 when the xs do not spread."""
    n = len(xs)
    mx, mz = sum(xs) / n, sum(zs) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    slope = sum((x - mx) * (z - mz) for x, z in zip(xs, zs, strict=True)) / sxx if sxx > 0 else 0.0
    return mx, mz, slope
