"""Learning beside demonstrations the RLPD way: symmetric sampling and LayerNorm critics.

After Ball, Smith, Kostrikov and Levine (2023), *Efficient online reinforcement
learning with offline data* (RLPD). Two of its three pieces are here (the third,
a large ensemble of critics, is not):

* **Symmetric sampling** (:class:`MixedReplayBuffer`): the demonstrations stay in a
  buffer of their own, and every gradient batch of ``B`` transitions takes
  ``k = round(rho B)`` of them from the demonstrations and ``B - k`` from the
  learner's own replay (``rho = demo_ratio``; RLPD's 0.5). The critic then keeps
  seeing what a good climb is worth however many of its own failures the learner
  has stored, and the actor's loss is taken on the demonstrated states too.
* **LayerNorm critics** (:class:`LayerNormSacPolicy`): a ``LayerNorm`` after every
  hidden linear layer of SAC's Q-networks (``Linear -> LayerNorm -> ReLU``), which
  bounds the critic's extrapolation to actions the data never showed (RLPD's
  remedy for the over-estimation that offline data otherwise causes).

Both are plain stable-baselines3 extension points (``replay_buffer_class`` and a
policy class), imported only when a run asks for them.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.sac.policies import SACPolicy


class MixedReplayBuffer(ReplayBuffer):
    """The learner's replay buffer; once :meth:`attach` is called, each batch is part demonstrations."""

    demos: ReplayBuffer | None = None
    """The demonstrations' buffer (None: plain replay)."""
    ratio: float = 0.0
    """Fraction of every batch drawn from :attr:`demos`."""

    def attach(self, demos: ReplayBuffer, ratio: float) -> None:
        """Draw ``round(ratio * batch_size)`` of every batch from ``demos`` from now on.

        Raises:
            ValueError: If ``ratio`` is outside (0, 1) or ``demos`` is empty.
        """
        if not 0.0 < ratio < 1.0:
            raise ValueError(f"demo ratio {ratio} is outside (0, 1)")
        if demos.size() == 0:
            raise ValueError("the demonstrations' buffer is empty")
        self.demos = demos
        self.ratio = float(ratio)

    def split(self, batch_size: int) -> tuple[int, int]:
        """How many of a batch come from the learner's replay and how many from the demonstrations."""
        if self.demos is None:
            return batch_size, 0
        k = min(max(round(self.ratio * batch_size), 1), batch_size - 1)
        return batch_size - k, k

    def sample(self, batch_size: int, env: Any = None) -> ReplayBufferSamples:
        """A batch of the learner's transitions and the demonstrations, in that order."""
        own_n, demo_n = self.split(batch_size)
        if demo_n == 0 or self.demos is None:
            return super().sample(batch_size, env)
        own = super().sample(own_n, env)
        demo = self.demos.sample(demo_n, env)
        parts: list[Any] = [None if a is None or b is None else th.cat([a, b]) for a, b in zip(own, demo, strict=True)]
        return ReplayBufferSamples(*parts)


class LayerNormCritic(ContinuousCritic):
    """SB3's continuous critic with a LayerNorm after every hidden linear layer of each Q-network."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Build SB3's critic, then rebuild its Q-networks with LayerNorm (the same arguments)."""
        super().__init__(*args, **kwargs)
        net_arch = list(kwargs["net_arch"])
        features_dim = int(kwargs["features_dim"])
        activation_fn = kwargs.get("activation_fn", th.nn.ReLU)
        action_dim = get_action_dim(self.action_space)
        self.q_networks = []
        for idx in range(self.n_critics):
            q_net = th.nn.Sequential(
                *create_mlp(
                    features_dim + action_dim, 1, net_arch, activation_fn, post_linear_modules=[th.nn.LayerNorm]
                )
            )
            self.add_module(f"qf{idx}", q_net)  # replaces SB3's plain network of the same name
            self.q_networks.append(q_net)


class LayerNormSacPolicy(SACPolicy):
    """SAC's policy with :class:`LayerNormCritic` critics (the actor unchanged)."""

    def make_critic(self, features_extractor: Any = None) -> ContinuousCritic:
        """The critic (and, called again by SB3, its target) with LayerNorm."""
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LayerNormCritic(**critic_kwargs).to(self.device)
