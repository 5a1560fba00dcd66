"""95 % intervals across seeds: Student's t for means, Wilson's score interval for rates."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Z = 1.959963984540054
# t_{0.975, df} for df = 1..30; beyond, the Cornish-Fisher expansion is within 1e-4.
_T975 = (
    *(12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281),
    *(2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860),
    *(2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423),
)


def t975(df: int) -> float:
    """The two-sided 95 % quantile of Student's t with ``df`` degrees of freedom."""
    if df < 1:
        raise ValueError("Student's t needs at least one degree of freedom")
    if df <= len(_T975):
        return _T975[df - 1]
    return Z + (Z**3 + Z) / (4 * df) + (5 * Z**5 + 16 * Z**3 + 3 * Z) / (96 * df**2)


@dataclass(frozen=True)
class Interval:
    """A mean and its 95 % interval [lo, hi] over ``n`` seeds (lo = hi = mean for n = 1)."""

    mean: float
    lo: float
    hi: float
    n: int

    def __format__(self, spec: str) -> str:
        """``mean ± half-width``; the sign option of ``spec`` applies to the mean only."""
        half = max(self.hi - self.mean, self.mean - self.lo)
        return f"{format(self.mean, spec)} ± {format(half, spec.replace('+', ''))}"


def mean_interval(values: Sequence[float]) -> Interval:
    """The sample mean with Student's t interval; NaN with ``n`` 0 for no values."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, 0)
    m = float(x.mean())
    if x.size < 2:
        return Interval(m, m, m, int(x.size))
    half = t975(x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return Interval(m, m - half, m + half, int(x.size))


def rate_interval(events: Sequence[bool]) -> Interval:
    """The event rate with Wilson's score interval, which stays inside [0, 1] and is not
    empty when no (or every) seed had the event."""
    n = len(events)
    p = sum(bool(e) for e in events) / n
    denom = 1 + Z**2 / n
    centre = (p + Z**2 / (2 * n)) / denom
    half = Z * math.sqrt(p * (1 - p) / n + Z**2 / (4 * n**2)) / denom
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), n)
