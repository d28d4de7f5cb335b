import itertools

import pytest

from suspension.settings import SettingsError
from suspension.task import splits


def test_ranges_are_disjoint_and_cover_the_low_seeds():
    ranges = sorted(splits.SPLITS.values(), key=lambda r: r.low)
    for a, b in itertools.pairwise(ranges):
        assert a.high <= b.low
    assert 0 in splits.TEST and 19 in splits.TEST and 1000 not in splits.TEST
    assert 1000 in splits.TRAIN and 10_000 not in splits.TRAIN and 10_000 in splits.VALIDATION


def test_check_names_seed_and_range():
    splits.check([1000, 9999], splits.TRAIN)
    with pytest.raises(SettingsError, match=r"seed 5 is outside the train seeds 1000-9999"):
        splits.check(5, splits.TRAIN)
    with pytest.raises(SettingsError, match="validation"):
        splits.check(range(9990, 10_001), splits.TRAIN, "--seeds")
    assert True not in splits.TRAIN
