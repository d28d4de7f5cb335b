"""Rerunnable tuning of the PID's gains and pose schedule on simulated traversals.

Procedure (``python -m suspension.training.tuning pid``):

1. Training scenarios only: step heights drawn from the 25-32 cm training
   range but never the evaluation heights (default 0.26, 0.29, 0.31 m) and
   episode seeds from 1000 up (evaluation uses seeds 0..N).
2. Cost of a parameter vector: mean peak |pitch| (deg) over the training
   episodes plus half the worst one, plus 50 per episode that does not cross.
3. Search: a (1+1) evolution strategy with the 1/5th success rule, seeded, so
   the same command gives the same gains bit for bit. It starts from the
   hand-made ``configs/pid_start.yaml`` (the schedule that first crossed the step: lift each
   wheel before it meets the face, lean while the rover spans the step).
4. The best vector is written as YAML (``--out``) with a header recording the
   command, the training set and the final cost.

Which parameters are tuned: the pitch loop's kp, ki, kd, the pitch-gain
schedule on the distance, and the feedforward pose knots. The roll loop is not
excited on a step across the path (roll stays near zero), so it cannot be tuned
here; it keeps the YAML's hand-set gains.

The MPC (``python -m suspension.training.tuning mpc``) is tuned by the same
search on the same training episodes, over the settings that shape its plan
(:data:`MPC_TUNED`: the planned-lift ramp, the contact and rate weights, the
rate limit and the fade of the model-mismatch feedback, and with ``reference:
schedule`` the effort weight that pulls towards the schedule); the horizon, the
solver and its caps are not tuned. Weights are searched in log space. The
shipped MPC came from two stages::

    python -m suspension.training.tuning mpc --budget 40 --seed 0 --out stage1.yaml
    python -m suspension.training.tuning mpc --budget 40 --seed 2 \
        --start suspension/controllers/configs/mpc_schedule_start.yaml

(the second stage's start is the first stage's result with ``reference:
schedule`` and ``r_effort: 1``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from suspension.controllers.pid import CONFIG_DIR, DEFAULT_CONFIG, PIDController, PIDSettings
from suspension.settings import to_dict
from suspension.types import Array

TRAIN_HEIGHTS = (0.26, 0.29, 0.31)
"""Default training step heights, m (inside 25-32 cm, not the evaluation heights)."""
TRAIN_SEED = 1000
"""First training seed (evaluation uses 0..N)."""
START_CONFIG = CONFIG_DIR / "pid_start.yaml"
"""The hand-made schedule the PID search starts from."""
MPC_START_CONFIG = CONFIG_DIR / "mpc_start.yaml"
"""The hand-set MPC settings its search starts from."""
FAIL_PENALTY = 50.0
"""Cost added per training episode that does not cross."""

_GAIN_SCALE = {"kp": 0.3, "ki": 0.3, "kd": 0.03}


MPC_TUNED: dict[str, tuple[float, float, float, bool]] = {
    "ramp_length": (0.05, 0.0, 1.0, False),
    "ramp_end": (0.02, -0.1, 0.3, False),
    "q_contact": (0.3, 1.0, 1e5, True),
    "q_pitch": (0.3, 1.0, 1e5, True),
    "r_rate": (0.3, 1e-3, 1e3, True),
    "rate_limit": (0.5, 1.0, 20.0, False),
    "bias_decay": (0.02, 0.0, 2.0, False),
}
"""MPC settings the search moves: name -> (step scale, low, high, log-scaled)."""
MPC_TUNED_SCHEDULE = {**MPC_TUNED, "r_effort": (0.3, 1e-3, 1e3, True)}
"""With ``reference: schedule`` the search also moves the weight pulling towards the schedule."""


def _mpc_params(s: Any) -> dict[str, tuple[float, float, float, bool]]:
    return MPC_TUNED_SCHEDULE if getattr(s, "reference", "rest") == "schedule" else MPC_TUNED


def _encode(s: PIDSettings) -> Array:
    parts = [
        [s.kp / _GAIN_SCALE["kp"], s.ki / _GAIN_SCALE["ki"], s.kd / _GAIN_SCALE["kd"]],
        np.asarray(s.gain_knots) / 0.3,
        np.asarray(s.ff_front_deg) / 3.0,
        np.asarray(s.ff_rear_deg) / 3.0,
    ]
    return np.concatenate([np.asarray(p, float) for p in parts])


def _decode(x: Array, base: PIDSettings) -> PIDSettings:
    n_g = len(base.gain_knots)
    n_f = len(base.ff_front_deg)
    i = 3
    gains = np.clip(x[i : i + n_g] * 0.3, 0.0, 20.0)
    i += n_g
    front = np.clip(x[i : i + n_f] * 3.0, -37.0, 37.0)
    i += n_f
    rear = np.clip(x[i : i + n_f] * 3.0, -37.0, 37.0)
    return dataclasses.replace(
        base,
        kp=float(np.clip(x[0] * _GAIN_SCALE["kp"], 0.0, 100.0)),
        ki=float(np.clip(x[1] * _GAIN_SCALE["ki"], 0.0, 100.0)),
        kd=float(np.clip(x[2] * _GAIN_SCALE["kd"], 0.0, 100.0)),
        gain_knots=tuple(round(float(v), 4) for v in gains),
        ff_front_deg=tuple(round(float(v), 3) for v in front),
        ff_rear_deg=tuple(round(float(v), 3) for v in rear),
    )


def _encode_mpc(s: Any) -> Array:
    out = []
    for name, (scale, _, _, log) in _mpc_params(s).items():
        v = float(getattr(s, name))
        out.append(math.log10(v) / scale if log else v / scale)
    return np.array(out)


def _decode_mpc(x: Array, base: Any) -> Any:
    vals = {}
    for xi, (name, (scale, lo, hi, log)) in zip(x, _mpc_params(base).items(), strict=True):
        v = 10.0 ** (xi * scale) if log else xi * scale
        vals[name] = round(float(np.clip(v, lo, hi)), 5)
    return dataclasses.replace(base, **vals)


def _build(settings: Any) -> Any:
    if isinstance(settings, PIDSettings):
        return PIDController(settings=settings)
    from suspension.controllers.mpc import MPCController

    return MPCController(settings=settings)


def training_cost(
    settings: Any, heights: Sequence[float] = TRAIN_HEIGHTS, seeds: Sequence[int] = (TRAIN_SEED,)
) -> tuple[float, list[float], int]:
    """Cost of PID settings on the training episodes.

    Returns:
        (cost, peak pitch of every episode in deg, number of failures).
    """
    from suspension.evaluation.harness import run_episode
    from suspension.task import Scenario, build_loop

    peaks: list[float] = []
    fails = 0
    for h in heights:
        scenario = Scenario(step_height=h)
        ctrl = _build(settings)
        loop = build_loop(scenario, ctrl.actuation)
        for seed in seeds:
            try:
                ep = run_episode(ctrl, scenario, seed, loop)
                peaks.append(float(ep.metrics["peak_pitch_deg"]))
                fails += 0 if ep.metrics["success"] else 1
            except Exception:  # a diverged simulation is a failed candidate, not a crash of the search
                peaks.append(60.0)
                fails += 1
    cost = float(np.mean(peaks) + 0.5 * np.max(peaks) + FAIL_PENALTY * fails)
    return cost, peaks, fails


def tune(
    base: Any,
    *,
    budget: int,
    seed: int,
    heights: Sequence[float] = TRAIN_HEIGHTS,
    seeds: Sequence[int] = (TRAIN_SEED,),
    sigma0: float = 1.0,
    verbose: bool = True,
) -> tuple[PIDSettings, float]:
    """(1+1)-ES with the 1/5th success rule over the encoded PID or MPC parameters."""
    encode, decode = (_encode, _decode) if isinstance(base, PIDSettings) else (_encode_mpc, _decode_mpc)
    rng = np.random.default_rng(seed)
    x = encode(base)
    best = decode(x, base)
    f_best, peaks, fails = training_cost(best, heights, seeds)
    sigma = sigma0
    t0 = time.perf_counter()
    if verbose:
        print(f"start cost {f_best:.3f} peaks {np.round(peaks, 2).tolist()} fails {fails}", flush=True)
    for it in range(budget):
        y = x + sigma * rng.standard_normal(x.shape)
        cand = decode(y, base)
        f, peaks, fails = training_cost(cand, heights, seeds)
        if f < f_best:
            x, best, f_best = encode(cand), cand, f
            sigma *= 1.5
            if verbose:
                print(
                    f"[{it + 1}/{budget}, {time.perf_counter() - t0:.0f} s] cost {f:.3f} "
                    f"peaks {np.round(peaks, 2).tolist()} fails {fails} sigma {sigma:.3f}",
                    flush=True,
                )
        else:
            sigma *= 1.5 ** (-0.25)
        sigma = float(np.clip(sigma, 0.05, 3.0))
    return best, f_best


def write_settings(settings: Any, path: Path, header: str) -> None:
    """Write settings as YAML with a comment header (atomically: nothing half written)."""
    body = yaml.safe_dump(to_dict(settings), sort_keys=False, default_flow_style=False)
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text("".join(f"# {line}\n" for line in header.splitlines()) + body)
    tmp.replace(path)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: ``python -m suspension.training.tuning pid [--budget N]``."""
    p = argparse.ArgumentParser(prog="python -m suspension.training.tuning", description=__doc__.splitlines()[0])
    p.add_argument("controller", choices=["pid", "mpc"], help="what to tune")
    p.add_argument("--budget", type=int, default=400, help="candidate evaluations (default 400)")
    p.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    p.add_argument("--heights", type=float, nargs="+", default=list(TRAIN_HEIGHTS), help="training step heights, m")
    p.add_argument("--train-seeds", type=int, nargs="+", default=[TRAIN_SEED], help="training episode seeds (>= 1000)")
    p.add_argument("--start", type=Path, help="starting YAML (default: configs/pid_start.yaml, configs/mpc_start.yaml)")
    p.add_argument("--out", type=Path, help="output YAML (default: configs/pid.yaml, configs/mpc.yaml)")
    args = p.parse_args(argv)
    if args.budget < 0:
        p.error(f"--budget={args.budget} is out of range: allowed 0 or more")
    for h in args.heights:
        if not 0.25 <= h <= 0.32:
            p.error(f"--heights value {h} is out of range: training heights lie in 0.25 to 0.32 m")
    for s in args.train_seeds:
        if s < 1000:
            p.error(f"--train-seeds value {s} is out of range: training seeds are 1000 or more (0..N evaluate)")
    from suspension.controllers.mpc import DEFAULT_CONFIG as MPC_CONFIG
    from suspension.controllers.mpc import MPCSettings
    from suspension.outputs import OutputError, check_writable
    from suspension.settings import SettingsError

    cls: Any = PIDSettings if args.controller == "pid" else MPCSettings
    start = args.start or (START_CONFIG if args.controller == "pid" else MPC_START_CONFIG)
    out = args.out or (DEFAULT_CONFIG if args.controller == "pid" else MPC_CONFIG)
    try:
        base = cls.load(start)
        check_writable(out, directory=False)  # fail now, not after the search
    except (OSError, SettingsError, OutputError) as exc:
        p.error(f"{exc}")
    best, _ = tune(base, budget=args.budget, seed=args.seed, heights=args.heights, seeds=args.train_seeds)
    final, peaks, fails = training_cost(best, args.heights, args.train_seeds)
    header = (
        f"{args.controller.upper()} settings, written by\n"
        f"  python -m suspension.training.tuning {args.controller} --budget {args.budget} --seed {args.seed} "
        f"--heights {' '.join(str(h) for h in args.heights)} --train-seeds {' '.join(map(str, args.train_seeds))}\n"
        f"training cost {final:.3f}, peak pitch {', '.join(f'{v:.2f}' for v in peaks)} deg, failures {fails}"
    )
    write_settings(best, out, header)
    print(f"wrote {out} (cost {final:.3f}; {math.fsum(peaks) / len(peaks):.2f} deg mean peak)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
