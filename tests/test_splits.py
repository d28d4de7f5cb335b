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


def test_the_spring_rate_benchmark_chooses_on_training_worlds_only(monkeypatch, capsys):
    """Before: it ran the passive rover on test seed 0 (the reported 32 cm step) and read the rate off that."""
    import importlib.util
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    path = Path(__file__).parents[1] / "benchmarks" / "spring_rate.py"
    spec = importlib.util.spec_from_file_location("spring_rate_benchmark", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    calls = []

    def evaluate(controller, scenario, world=None):
        calls.append((scenario.seed, world is not None, scenario.spring_rate))
        # Training worlds favour 100 N m/rad, the test world 50: a choice made on the test world picks 50.
        best = 100.0 if world is not None else 50.0
        metrics = {"peak_pitch_deg": 10.0 + abs(scenario.spring_rate - best) / 10.0, "success": True}
        return SimpleNamespace(episodes=[SimpleNamespace(metrics=metrics)])

    monkeypatch.setattr(bench, "evaluate", evaluate)
    monkeypatch.setattr(sys, "argv", ["spring_rate.py", "--rates", "20,50,100", "--seeds", "1000-1002"])
    assert bench.main() == 0
    out = capsys.readouterr().out
    assert "chosen on the training worlds: 100 N m/rad" in out and "| 100 (chosen) |" in out, out
    training = [seed for seed, on_world, _ in calls if on_world]
    assert len(training) == 3 * 3 * 3 and set(training) == {1000, 1001, 1002}  # rates x heights x seeds
    assert {seed for seed, on_world, _ in calls if not on_world} == {0}  # the test world: reported only
    with pytest.raises(SettingsError, match="outside the train seeds"):
        bench.parse_seeds("0-2")
