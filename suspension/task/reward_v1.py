"""The v1 reward: any crossing above any failure, a lower peak above a higher one, every term O(1).

Per control step ``t`` of the agent (from ``act_distance`` on), with ``P_t`` the
running peak of true |pitch| in degrees since the agent took over, ``X_t`` the
forward chassis travel counted up to a cap and ``a_t`` the normalised action:

    r_t = - w_peak (P_t - P_{t-1})
          + w_progress (X_t - X_{t-1}),        X_t = min(X_{t-1} + max(dx_t, 0), cap)
          - w_effort mean((a_t - a_{t-1})^2)
          + w_success [the episode ends crossed]  - w_failure [it ends in any failure]

The peak term sums to ``-w_peak`` times the episode's peak pitch (the harness's
headline metric), the progress term to at most ``w_progress x cap``. An episode
ends **crossed** one settle second (:data:`~suspension.task.rules.SETTLE_TIME`)
after the harness's crossing criterion, as a harness episode does; it ends in a
**failure**, terminal (never truncated: the critic must not bootstrap through a
stall), on |pitch| above 20 deg or |yaw| above 10 deg (the paper's limits), a
diverging simulation, a stall (less than 5 cm of travel over ``stall_steps``
steps) or the step limit.

**Ordering.** A crossing's peak is below the 20 deg limit, so its return is at
least ``w_success - 20 w_peak - 4 w_effort N`` (``N`` its steps at most); a
failure's at most ``-w_failure + w_progress cap``. :meth:`V1Weights.margin` is
the difference, and settings whose margin is not positive are refused: with the
defaults (10, 10, 0.25 per deg, 1 per m up to 3 m, 0.0005) it is 11.0, so any
crossing returns more than any failure, and among crossings one degree less of
peak pitch is worth 0.25. :func:`episode_return` applies the same terms to a
harness episode's trace, so the ordering can be checked on the classical
controllers' own episodes (``tests/test_env_v1.py``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.settings import check_range
from suspension.sim.kinematics import LINK_LIMIT
from suspension.task import rules

TERMS = ("success", "failure", "peak", "progress", "effort")
"""Names of the terms, as the env reports them in ``info`` (``reward_<name>``)."""


@dataclass(frozen=True)
class V1Weights:
    """The v1 reward's weights (module docstring)."""

    success: float = 10.0
    """Reward when the episode ends crossed (after the harness's settle second)."""
    failure: float = 10.0
    """Penalty when it ends in any failure (stall, pitch or yaw limit, divergence, timeout)."""
    peak: float = 0.25
    """Penalty per degree by which the running peak |pitch| grows (sums to ``peak`` x the episode's peak)."""
    progress: float = 1.0
    """Reward per metre of forward chassis travel, counted up to ``progress_cap`` metres per episode."""
    progress_cap: float = 3.0
    """Forward travel beyond which progress earns nothing more, m (bounds what a failure can collect)."""
    effort: float = 0.0005
    """Penalty per step on the mean squared change of the normalised action (at most 4 per step)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_range(f"v1 weight {f.name}", getattr(self, f.name), 0.0, 1e4)
        check_range("v1 weight progress_cap", self.progress_cap, 0.0, 100.0, unit="m")

    def margin(self, steps: int) -> float:
        """The worst crossing's return minus the best failure's, for episodes of at most ``steps`` steps.

        Positive: any crossing beats any failure (module docstring).
        """
        worst_crossing = self.success - self.peak * rules.PITCH_LIMIT_DEG - 4.0 * self.effort * steps
        best_failure = -self.failure + self.progress * self.progress_cap
        return worst_crossing - best_failure


@dataclass
class V1State:
    """What the reward carries from one step to the next within an episode."""

    peak: float = 0.0
    """Running peak |pitch| since the agent took over, deg."""
    progress: float = 0.0
    """Forward travel counted so far, m (at most the cap)."""


def step_terms(w: V1Weights, state: V1State, pitch: float, dx: float, action_change: float) -> dict[str, float]:
    """The dense terms of one step (``success`` and ``failure`` 0), updating ``state``.

    Args:
        w: The weights.
        state: The episode's reward state (updated in place).
        pitch: True chassis pitch after the step, rad.
        dx: Forward chassis travel in the step, m.
        action_change: Mean squared change of the normalised action from the previous step.
    """
    peak = max(state.peak, abs(math.degrees(pitch)))
    rise, state.peak = peak - state.peak, peak
    gained = min(state.progress + max(dx, 0.0), w.progress_cap) - state.progress
    state.progress += gained
    return {
        "success": 0.0,
        "failure": 0.0,
        "peak": -w.peak * rise,
        "progress": w.progress * gained,
        "effort": -w.effort * action_change,
    }


def end_terms(w: V1Weights, outcome: str) -> dict[str, float]:
    """The terminal terms of an episode that ends with ``outcome`` (``""``: it goes on)."""
    return {
        "success": w.success if outcome == "crossed" else 0.0,
        "failure": -w.failure if outcome and outcome != "crossed" else 0.0,
    }


def episode_return(
    trace: dict[str, Any],
    outcome: str,
    w: V1Weights | None = None,
    *,
    act_distance: float = rules.ACT_DISTANCE,
    stall_steps: int = 100,
    max_steps: int = rules.PAPER_STEPS,
    gamma: float = 1.0,
) -> float:
    """The v1 return of a harness episode (:func:`suspension.evaluation.harness.run_episode`'s trace).

    The agent's steps are those from the first at which the observed distance to the face is at most
    ``act_distance``; effort reads the commanded targets (0 where a controller commands none, the springs).
    The episode fails where the env's would: at the first step past the pitch or yaw limit, after
    ``stall_steps`` steps with less than 5 cm of travel, or at ``max_steps`` without a crossing; otherwise it
    ends as the harness says (``crossed``, or a failure).

    Args:
        trace: The harness episode's trace (columns ``pitch_true``, ``yaw_true``, ``x``, ``distance_est``,
            ``cmd_rl`` .. ``cmd_fr``).
        outcome: The harness episode's outcome.
        w: The weights (default :class:`V1Weights`).
        act_distance: Distance at which the agent takes over, m.
        stall_steps: The env's stall window, steps (0: none).
        max_steps: The env's step limit without a crossing.
        gamma: Discount per step (1: the plain sum).
    """
    w = w or V1Weights()
    near = np.flatnonzero(np.asarray(trace["distance_est"]) <= act_distance)
    start = int(near[0]) if near.size else len(trace["x"])
    cmds = np.stack([trace[f"cmd_{k}"] for k in ("rl", "rr", "fl", "fr")], axis=1) / LINK_LIMIT
    cmds = np.nan_to_num(cmds, nan=0.0)
    state, total, discount = V1State(), 0.0, 1.0
    x_prev = float(trace["x"][start - 1]) if start > 0 else float(trace["x"][0])
    a_prev = cmds[start - 1] if start > 0 else np.zeros(4)
    end = ""
    for t in range(start, len(trace["x"])):
        x = float(trace["x"][t])
        terms = step_terms(w, state, float(trace["pitch_true"][t]), x - x_prev, float(np.mean((cmds[t] - a_prev) ** 2)))
        x_prev, a_prev = x, cmds[t]
        k = t - start + 1  # the agent's steps so far
        if abs(math.degrees(trace["pitch_true"][t])) > rules.PITCH_LIMIT_DEG:
            end = "pitch"
        elif abs(math.degrees(trace["yaw_true"][t])) > rules.YAW_LIMIT_DEG:
            end = "yaw"
        elif t == len(trace["x"]) - 1:
            end = outcome
        elif outcome != "crossed" and stall_steps and k > stall_steps:
            if x - float(trace["x"][t - stall_steps]) < rules.STALL_DISTANCE:
                end = "stalled"
        if not end and outcome != "crossed" and k >= max_steps:
            end = "timeout"
        terms.update(end_terms(w, end))
        total += discount * sum(terms.values())
        discount *= gamma
        if end:
            break
    return total
