"""Small-sample statistics for the report, on scipy.stats: t-based confidence intervals, the paired t-test
and the paired Wilcoxon signed-rank test.

The wrappers fix what scipy leaves to the caller: pairs with a non-finite value are dropped, and the
degenerate samples a sweep does produce (every difference zero, one pair, no pairs) get a defined answer
instead of a NaN with a RuntimeWarning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import stats

# Pairs with equal contact rates (mostly both zero) say nothing about which method is safer: they are left
# out of the signed-rank test, as Wilcoxon proposed; `Paired.n` counts the pairs that remain.
WILCOXON_ZERO_METHOD = "wilcox"


@dataclass(frozen=True)
class Summary:
    n: int
    mean: float
    sd: float
    se: float
    ci: float  # half-width of the 95 % t interval; nan below two samples

    def as_dict(self) -> dict:
        return {"n": self.n, "mean": self.mean, "sd": self.sd, "se": self.se, "ci95": self.ci}


class Paired(NamedTuple):
    """A two-sided paired test: its statistic, p-value and the number of pairs it used."""

    statistic: float
    p: float
    n: int


def t_quantile(p: float, df: float) -> float:
    """The p quantile of Student's t with df degrees of freedom."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"t quantile needs 0 < p < 1, got {p}")
    if not df > 0:
        raise ValueError(f"t distribution needs df > 0, got {df}")
    return float(stats.t.ppf(p, df))


def summarize(values, level: float = 0.95) -> Summary:
    """Mean, sample standard deviation, standard error and the t-based CI half-width of the finite `values`."""
    x = np.asarray(list(values), dtype=np.float64)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return Summary(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if n == 1:
        return Summary(1, mean, math.nan, math.nan, math.nan)
    sd = float(x.std(ddof=1))
    se = sd / math.sqrt(n)
    return Summary(n, mean, sd, se, t_quantile(0.5 + level / 2.0, n - 1) * se)


def _differences(a, b) -> np.ndarray:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired samples need equal lengths, got {a.shape} and {b.shape}")
    d = a - b
    return d[np.isfinite(a) & np.isfinite(b)]


def paired_t_test(a, b) -> Paired:
    """Two-sided paired t-test of mean(a - b) = 0.

    Differences without spread give p = 1 when they are all zero and p = 0 otherwise, the limits of the
    test (scipy returns NaN there); fewer than two pairs give NaN.
    """
    d = _differences(a, b)
    n = int(d.size)
    if n < 2:
        return Paired(math.nan, math.nan, n)
    if np.all(d == d[0]):
        return Paired(0.0, 1.0, n) if d[0] == 0.0 else Paired(math.copysign(math.inf, d[0]), 0.0, n)
    res = stats.ttest_1samp(d, 0.0)
    return Paired(float(res.statistic), float(res.pvalue), n)


def wilcoxon_signed_rank(a, b) -> Paired:
    """Two-sided paired Wilcoxon signed-rank test of a - b symmetric about zero.

    Zero differences are dropped (WILCOXON_ZERO_METHOD) and `n` counts the pairs left; none left gives
    statistic 0 and p = 1, as the t-test does for identical samples. scipy's method="auto" takes the exact
    distribution up to 50 distinct nonzero differences, and with ties every sign permutation up to 13
    pairs, the tie-corrected normal approximation above: deterministic either way.
    """
    d = _differences(a, b)
    d = d[d != 0.0]
    n = int(d.size)
    if n == 0:
        return Paired(0.0, 1.0, 0)
    res = stats.wilcoxon(d, zero_method=WILCOXON_ZERO_METHOD)
    return Paired(float(res.statistic), float(res.pvalue), n)
