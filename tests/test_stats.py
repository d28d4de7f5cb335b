"""The statistics: known answers, determinism, and paired differences that decide only when they can."""

import math

import numpy as np
import pytest

from suspension.evaluation import stats


def test_wilson_known_answer_and_edges():
    ci = stats.wilson(3, 20)
    assert ci.mean == pytest.approx(0.15)
    assert (ci.low, ci.high) == pytest.approx((0.0524, 0.3604), abs=1e-4)  # the textbook Wilson interval
    none, every = stats.wilson(0, 20), stats.wilson(20, 20)
    assert none.low == 0.0 and 0.1 < none.high < 0.2
    assert every.high == pytest.approx(1.0) and 0.8 < every.low < 0.9


def test_bootstrap_interval_contains_the_mean_narrows_with_n_and_is_seeded():
    rng = np.random.default_rng(0)
    small = rng.normal(15.0, 1.0, 10)
    large = rng.normal(15.0, 1.0, 200)
    a, b = stats.mean_interval(small), stats.mean_interval(small)
    assert a == b  # same values, same interval, bit for bit
    assert a.low < a.mean < a.high
    big = stats.mean_interval(large)
    assert (big.high - big.low) < (a.high - a.low)
    assert big.low < 15.0 < big.high
    assert stats.mean_interval([17.34, 17.34, 17.34]) == stats.Interval(17.34, 17.34, 17.34, 3)
    assert stats.mean_interval([]).n == 0 and math.isnan(stats.mean_interval([math.nan]).mean)


def _eps(values, fail=()):
    return {s: {"peak_pitch_deg": v, "success": s not in fail} for s, v in enumerate(values)}


def test_paired_difference_decides_by_the_interval_and_reverses_with_the_pair():
    rng = np.random.default_rng(1)
    world = rng.normal(15.0, 2.0, 20)  # the worlds vary a lot; the difference between controllers does not
    a = _eps(world - 0.3 + rng.normal(0, 0.05, 20))
    b = _eps(world)
    ab, ba = stats.paired("a", "b", a, b, "peak_pitch_deg"), stats.paired("b", "a", b, a, "peak_pitch_deg")
    assert ab.verdict == "a lower" and ba.verdict == "a lower"
    assert ab.difference.mean == pytest.approx(-ba.difference.mean)
    # Unpaired, the world's spread would swamp 0.3 deg: the pairing is what decides it.
    ia, ib = stats.mean_interval([e["peak_pitch_deg"] for e in a.values()]), stats.mean_interval(world)
    assert ia.high > ib.low
    same = stats.paired("a", "b", b, _eps(world + rng.normal(0, 0.05, 20)), "peak_pitch_deg")
    assert same.verdict == "no difference shown"


def test_a_failure_removes_its_seed_from_the_pair_and_is_counted():
    a = _eps([1.0, 1.0, 1.0, 50.0], fail=(3,))
    b = _eps([2.0, 2.1, 1.9, 2.0])
    p = stats.paired("a", "b", a, b, "peak_pitch_deg")
    assert p.difference.n == 3 and p.excluded == 1
    assert p.difference.mean == pytest.approx(-1.0)  # the failed seed's 50 deg is not averaged in
    lonely = stats.paired("a", "b", _eps([1.0]), _eps([2.0]), "peak_pitch_deg")
    assert lonely.verdict == "too few shared crossings"
