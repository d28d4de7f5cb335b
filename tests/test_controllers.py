"""Every registered controller: protocol, finite in-range commands, seeded reset, the harness."""

import math

import numpy as np
import pytest

from suspension.controllers import LINK_LIMIT, Controller, Observation, UnknownControllerError, available, make
from suspension.evaluation.harness import evaluate
from suspension.task.scenario import Scenario

NAMES = available()


def observations():
    rng = np.random.default_rng(0)
    for k in range(30):
        yield Observation(
            t=0.02 * k,
            pitch=math.radians(rng.uniform(-15, 15)),
            roll=math.radians(rng.uniform(-5, 5)),
            pitch_rate=rng.uniform(-0.5, 0.5),
            roll_rate=rng.uniform(-0.2, 0.2),
            distance=3.0 - 0.1 * k,
            obstacle_height=0.32,
            link_angles=rng.uniform(-0.3, 0.3, 4),
            link_rates=rng.uniform(-0.5, 0.5, 4),
        )


@pytest.mark.parametrize("name", NAMES)
def test_protocol_and_commands(name):
    ctrl = make(name)
    assert isinstance(ctrl, Controller)
    assert ctrl.name == name
    assert ctrl.actuation in ("servo", "passive")
    ctrl.reset(seed=1)
    for obs in observations():
        cmd = ctrl.act(obs)
        if ctrl.actuation == "passive":
            assert cmd is None
            continue
        cmd = np.asarray(cmd)
        assert cmd.shape == (4,)
        assert np.all(np.isfinite(cmd))
        assert np.all(np.abs(cmd) <= LINK_LIMIT + 1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_seeded_reset_reproduces(name):
    ctrl = make(name)

    def run():
        ctrl.reset(seed=7)
        return [ctrl.act(o) for o in observations()]

    a, b = run(), run()
    for x, y in zip(a, b, strict=True):
        assert (x is None and y is None) or np.array_equal(x, y)


@pytest.mark.parametrize("name", NAMES)
def test_goes_through_the_harness(name):
    scen = Scenario(step_height=0.1, approach=0.6, time_limit=2.0)
    res = evaluate(name, scen, episodes=1)
    m = res.episodes[0].metrics
    assert res.controller == name
    assert np.isfinite(m["peak_pitch_deg"])
    assert len(res.episodes[0].trace["t"]) > 10


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(UnknownControllerError, match="choose one of passive"):
        make("nope")
