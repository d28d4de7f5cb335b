"""Statistics that say who is better, by how much, and how sure.

Every interval here is a 95% interval, seeded, so the same episodes give the
same interval bit for bit.

* **A metric's mean** over the episodes that crossed: a bootstrap interval
  (:func:`scipy.stats.bootstrap`, BCa, 9,999 resamples; the percentile method
  where BCa is undefined, e.g. every value equal, which gives a zero-width
  interval).
* **Success**: the Wilson score interval of k crossings in n episodes
  (:meth:`scipy.stats.binomtest(k, n).proportion_ci(method="wilson")`), which
  stays inside [0, 1] and is honest at k = 0 or k = n.
* **Paired differences.** Controllers evaluated on the same episode seeds see
  the same worlds, so their difference is taken world by world:
  ``d_i = m_A(seed_i) - m_B(seed_i)`` over the seeds on which *both* crossed,
  and the interval is the bootstrap interval of the mean of ``d``. A pair is
  decided only when that interval excludes 0; a failure of either on a seed
  removes the seed from the pair (and is counted beside it), it is never
  scored as a number.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 9_999
SEED = 20_260_000
"""Seed of every bootstrap (the resampling is part of the statistic, so it is fixed)."""


@dataclass(frozen=True)
class Interval:
    """A mean (or rate) and its 95% interval."""

    mean: float
    low: float
    high: float
    n: int
    """Values the interval is over."""

    def __str__(self) -> str:
        if self.n == 0 or not math.isfinite(self.mean):
            return "-"
        return f"{self.mean:.2f} [{self.low:.2f}, {self.high:.2f}]"


def mean_interval(values: Sequence[float]) -> Interval:
    """The mean of ``values`` (non-finite ones dropped) with its 95% bootstrap interval."""
    x = np.asarray([v for v in values if math.isfinite(float(v))], dtype=float)
    if len(x) == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    m = float(x.mean())
    if len(x) == 1 or float(np.ptp(x)) == 0.0:
        return Interval(m, m, m, len(x))
    from scipy import stats

    low = high = math.nan
    # BCa first; the percentile method where BCa is degenerate (e.g. one distinct outlier).
    for method in ("BCa", "percentile"):
        res = stats.bootstrap(
            (x,),
            np.mean,
            n_resamples=RESAMPLES,
            confidence_level=CONFIDENCE,
            method=method,
            rng=np.random.default_rng(SEED),
        )
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(low) and math.isfinite(high):
            break
    return Interval(m, low, high, len(x))


def wilson(successes: int, n: int) -> Interval:
    """The success rate k/n with its 95% Wilson score interval."""
    if n <= 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    from scipy import stats

    ci = stats.binomtest(successes, n).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return Interval(successes / n, float(ci.low), float(ci.high), n)


@dataclass(frozen=True)
class PairedDifference:
    """Controller ``a`` minus controller ``b`` on the worlds both crossed."""

    a: str
    b: str
    metric: str
    difference: Interval
    """Mean of ``m_a - m_b`` over the shared crossing seeds, with its interval."""
    excluded: int
    """Seeds dropped because one or both failed there."""

    @property
    def verdict(self) -> str:
        """Which is lower (better, for pitch) with 95% confidence, or that the data cannot tell."""
        d = self.difference
        if d.n < 2 or not math.isfinite(d.low):
            return "too few shared crossings"
        if d.high < 0.0:
            return f"{self.a} lower"
        if d.low > 0.0:
            return f"{self.b} lower"
        return "no difference shown"


Episodes = Mapping[int, Mapping[str, Any]]
"""A controller's episode metrics keyed by episode seed."""


def paired(a: str, b: str, episodes_a: Episodes, episodes_b: Episodes, metric: str) -> PairedDifference:
    """The paired difference of ``metric`` between two controllers' episodes keyed by seed."""
    shared = sorted(set(episodes_a) & set(episodes_b))
    both = [s for s in shared if episodes_a[s]["success"] and episodes_b[s]["success"]]
    d = [float(episodes_a[s][metric]) - float(episodes_b[s][metric]) for s in both]
    return PairedDifference(a, b, metric, mean_interval(d), len(shared) - len(both))


def all_pairs(
    results: Mapping[str, Mapping[int, Mapping[str, Any]]], metric: str = "peak_pitch_deg"
) -> list[PairedDifference]:
    """Every pair of controllers (in the order given), ``a`` before ``b``."""
    names = list(results)
    return [paired(a, b, results[a], results[b], metric) for i, a in enumerate(names) for b in names[i + 1 :]]
