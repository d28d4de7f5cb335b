"""The residual action head: its zero action is the base controller, bit for bit, in the env and the harness."""

import numpy as np
import pytest

from suspension.controllers import make
from suspension.controllers.residual import ActionHead, ActionSettings
from suspension.controllers.sac import PolicyLoadError, SacController
from suspension.envs.step_traversal import StepTraversalEnv
from suspension.evaluation.harness import run_episode
from suspension.settings import SettingsError
from suspension.sim.kinematics import LINK_LIMIT
from suspension.task import protocol
from suspension.task.observation import Observation
from suspension.task.scenario import Scenario

RESIDUAL = {"form": "residual", "base": "pid", "scale_deg": 5.0, "symmetric": True}
SEED = 1234


class _Space:
    def __init__(self, n):
        self.shape = (n,)


class ZeroModel:
    """An SB3-shaped model whose deterministic action is always zero."""

    def __init__(self, n_obs, n_act):
        self.observation_space, self.action_space = _Space(n_obs), _Space(n_act)
        self.calls = 0

    def predict(self, x, deterministic=True):
        assert deterministic and x.shape == self.observation_space.shape
        self.calls += 1
        return np.zeros(self.action_space.shape, dtype=np.float32), None


def _world(h=0.32, seed=SEED):
    return protocol.load("field").world(Scenario(step_height=h), seed)


def test_zero_residual_in_the_env_is_the_pid_bit_for_bit():
    env = StepTraversalEnv(protocol="field", action=RESIDUAL, observation="full", reward="shaped")
    obs, _info = env.reset(seed=0, options={"height": 0.32, "episode_seed": SEED})
    assert obs.shape == (16,) and env.action_space.shape == (2,)
    pitch = []
    while True:
        obs, _, term, trunc, last = env.step(np.zeros(2))
        pitch.append(env.loop.truth().pitch)
        if term or trunc:
            break
    ref = run_episode(make("pid"), _world(), SEED).trace["pitch_true"]
    n = len(pitch)
    start = [k for k in range(len(ref) - n + 1) if np.array_equal(ref[k : k + n], pitch)]
    assert start, "the env's zero-residual episode differs from the PID's"
    assert last["outcome"] == "crossed"


def test_zero_residual_adapter_is_the_pid_in_the_harness():
    ctrl = SacController(model=ZeroModel(16, 2), observation="full", action=ActionSettings(**RESIDUAL))
    a = run_episode(ctrl, _world(), SEED).metrics
    b = run_episode(make("pid"), _world(), SEED).metrics
    assert ctrl.model.calls > 50
    assert a["peak_pitch_deg"] == b["peak_pitch_deg"] and a["outcome"] == b["outcome"] == "crossed"


def test_a_residual_moves_the_links_from_the_base():
    # The check above must be able to fail: a non-zero residual gives another episode.
    class Up(ZeroModel):
        def predict(self, x, deterministic=True):
            return np.ones(2, dtype=np.float32), None

    ctrl = SacController(model=Up(16, 2), observation="full", action=ActionSettings(**RESIDUAL))
    a = run_episode(ctrl, _world(), SEED).metrics
    b = run_episode(make("pid"), _world(), SEED).metrics
    assert a["peak_pitch_deg"] != b["peak_pitch_deg"]


def test_symmetric_targets_are_equal_left_and_right_and_bounded():
    head = ActionHead(ActionSettings(**RESIDUAL))
    head.reset(seed=0)
    head.observe(
        Observation(t=0.0, pitch=0.0, roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=0.5, obstacle_height=0.32)
    )
    u = head.targets(np.array([0.3, -1.0]))
    assert u[0] - head.command[0] == pytest.approx(u[1] - head.command[1])
    assert u[2] - head.command[2] == pytest.approx(np.radians(-5.0))
    assert np.all(np.abs(u) <= LINK_LIMIT)
    absolute = ActionHead(ActionSettings(symmetric=True))
    assert np.allclose(
        absolute.targets(np.array([1.0, -0.5])), [LINK_LIMIT, LINK_LIMIT, -LINK_LIMIT / 2, -LINK_LIMIT / 2]
    )


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"form": "rate"}, "action form"),
        ({"scale_deg": 0.0}, "scale_deg"),
        ({"scale_deg": 90.0}, "scale_deg"),
        ({"form": "residual", "base": "sac"}, "action base"),
        ({"form": "residual", "base": "nope"}, "action base"),
    ],
)
def test_bad_action_settings_are_refused(bad, match):
    with pytest.raises(SettingsError, match=match):
        ActionSettings(**bad)


def test_adapter_refuses_a_model_of_the_wrong_action_size():
    with pytest.raises(PolicyLoadError, match="2 actions"):
        SacController(model=ZeroModel(16, 4), observation="full", action=ActionSettings(**RESIDUAL))
