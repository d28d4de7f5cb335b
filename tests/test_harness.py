"""The harness end to end on the real rover."""

import dataclasses

import numpy as np
import pytest

from suspension.evaluation.harness import evaluate
from suspension.settings import SettingsError
from suspension.task.scenario import Scenario


def test_passive_crosses_and_is_deterministic():
    scen = Scenario()
    a = evaluate("passive", scen, episodes=1).episodes[0]
    b = evaluate("passive", scen, episodes=1).episodes[0]
    assert a.metrics["success"]
    assert a.metrics["max_closure_violation_mm"] < 1.0
    assert 5.0 < a.metrics["peak_pitch_deg"] < 40.0
    for key in a.trace:
        if key != "ctrl_time":  # wall-clock timing is the one thing allowed to differ
            assert np.array_equal(a.trace[key], b.trace[key], equal_nan=True), key


def test_flat_ground_success_means_reaching_the_finish_line():
    # No face to cross: success is driving the course to its end, level.
    short = evaluate("passive", Scenario(step_height=0.0, time_limit=2.0)).episodes[0].metrics
    assert not short["success"] and np.isnan(short["time_to_cross_s"])
    m = evaluate("passive", Scenario(step_height=0.0)).episodes[0].metrics
    assert m["success"] and np.isfinite(m["time_to_cross_s"])
    assert m["peak_pitch_deg"] < 3.0


def test_episode_seeds():
    res = evaluate(
        "passive", dataclasses.replace(Scenario(step_height=0.1, approach=0.6, time_limit=1.0), seed=5), episodes=2
    )
    assert [e.seed for e in res.episodes] == [5, 6]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("step_height", 0.5, "step height=0.5 is out of range: allowed 0 to 0.45 m"),
        ("speed", 0.0, "speed=0.0 is out of range: allowed 0.05 to 2 m/s"),
        ("friction", 5.0, "friction=5.0 is out of range: allowed 0.05 to 3"),
        ("payload_kg", -1.0, "payload=-1.0 is out of range: allowed 0 to 30 kg"),
        ("imu_noise", "perfect", "imu noise='perfect' is not valid"),
        ("spring_rate", -1.0, "spring_rate=-1.0 is out of range"),
    ],
)
def test_bad_scenarios_are_refused(field, value, message):
    with pytest.raises(SettingsError, match=message):
        Scenario(**{field: value})
