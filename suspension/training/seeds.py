"""Several training seeds, each tested on the test worlds, aggregated with rliable.

``suspension-train --algo sac --seeds 0-4 --jobs 2 --out runs/sac`` trains one run
per seed into ``runs/sac/seed_<k>/`` (the single-run files of
:mod:`suspension.training.train`), then scores each run's *kept* policy
(``best_model.zip``, chosen on validation worlds; ``final_model.zip`` when no
evaluation kept one) in the evaluation harness on the **test worlds**: episode
seeds ``0 .. episodes-1`` of the run's protocol at ``height`` (default the 32 cm
step, 20 worlds). The test worlds took part in no choice: training draws its
worlds from the train seeds and the kept checkpoint is chosen on validation
seeds (:mod:`suspension.task.splits`). ``pid`` and ``passive`` are scored on the
same worlds as the references of the targets.

Files: ``seed_<k>/test.json`` (one row per test world), ``summary.json`` and
``summary.md`` (per seed and aggregated), ``learning_curves_seeds.png`` (the
validation score against timesteps, median and range over seeds).

**Statistics.** Failures are counted, never averaged in: a seed's mean peak pitch
is over the worlds it crossed; its paired difference to a reference is over the
worlds both crossed (:func:`suspension.evaluation.stats.paired`). Across seeds,
rliable (Agarwal et al., 2021) gives the interquartile mean (IQM) of peak pitch
over every (seed, world) that crossed and the success rate, each with a 95%
stratified-bootstrap interval (runs resampled within each world; seeded, so the
same runs give the same interval).

**Interrupts.** SIGINT (Ctrl-C) or SIGTERM to the command stops every worker
before it returns: the signal becomes :class:`Interrupted` in the main process,
whose pool then terminates its workers; a worker ignores SIGINT (a terminal's
Ctrl-C reaches the whole process group, and the main process decides) and takes
SIGTERM as an interrupt, so an unfinished seed's training removes the directory
it created, as a single run does.

**Targets** (each seed, on the test worlds): success >= 95 % and mean peak pitch
at least 2 deg below passive's on the same worlds (paired difference <= -2 deg).
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.settings import SettingsError
from suspension.task import splits

SUCCESS_TARGET = 0.95
"""Each seed's success on the test worlds."""
FLOOR_FACTOR = 1.05
"""Each seed's mean peak pitch over its crossings at most this many times its worlds' floor (the mechanism's
least peak pitch over the step, :mod:`suspension.analysis.floor`)."""
REFERENCES = ("passive", "pid")
"""Classical controllers scored on the same test worlds."""
BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 20_260_000


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,3,7"``; ``"2"``. Raises SettingsError naming the text."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            a, b = int(lo), int(hi) if hi else int(lo)
            if b < a:
                raise ValueError
            seeds.extend(range(a, b + 1))
    except ValueError:
        raise SettingsError(f"--seeds {text!r}: expected N, A-B or a comma list of them (e.g. 0-4)") from None
    if not seeds or min(seeds) < 0 or max(seeds) > 2**31 - 1 or len(set(seeds)) != len(seeds):
        raise SettingsError(f"--seeds {text!r}: seeds must be distinct integers in 0..2147483647")
    if len(seeds) > 64:
        raise SettingsError(f"--seeds {text!r}: {len(seeds)} seeds, at most 64")
    return seeds


@dataclass(frozen=True)
class TestWorlds:
    """The worlds every kept policy and reference is scored on."""

    __test__ = False  # not a pytest test class, whatever its name

    protocol: str = "field"
    """Protocol of the worlds (the run's own)."""
    height: float = 0.32
    """Step height, m."""
    episodes: int = 20
    """Worlds: episode seeds ``0 .. episodes - 1`` (test seeds only)."""

    def __post_init__(self) -> None:
        from suspension.settings import check_range

        check_range("test height", self.height, 0.05, 0.45, unit="m")
        check_range("test episodes", self.episodes, 1, splits.TEST.high)
        splits.check(list(range(self.episodes)), splits.TEST, "test world")

    def text(self) -> str:
        """``field protocol, 0.32 m, test worlds 0-19``."""
        return f"{self.protocol} protocol, {self.height:g} m, test worlds 0-{self.episodes - 1}"


def score_controller(ctrl: Any, worlds: TestWorlds) -> list[dict[str, Any]]:
    """One harness episode per test world; a row each (seed, outcome, crossed, peak pitch and roll)."""
    from suspension.evaluation.harness import run_episode
    from suspension.task import protocol
    from suspension.task.scenario import Scenario

    proto = protocol.load(worlds.protocol)
    rows = []
    for seed in range(worlds.episodes):
        m = run_episode(ctrl, proto.world(Scenario(step_height=worlds.height, seed=seed), seed), seed).metrics
        rows.append(
            {
                "seed": seed,
                "outcome": str(m["outcome"]),
                "crossed": bool(m["crossed"]),
                "peak_pitch_deg": float(m["peak_pitch_deg"]),
                "peak_roll_deg": float(m.get("peak_roll_deg", math.nan)),
                "floor_deg": float(m.get("floor_deg", math.nan)),
            }
        )
    return rows


def kept_model(run: Path) -> Path:
    """The run's kept policy: ``best_model.zip`` (validation's choice), else ``final_model.zip``."""
    best = run / "best_model.zip"
    return best if best.is_file() else run / "final_model.zip"


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM reached a several-seed run; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_interrupted(signum: int, frame: Any) -> None:
    raise Interrupted(signum)


_IN_TASK = False
"""In a worker: whether it is running a task (else SIGTERM has nothing to unwind)."""


def _worker_sigterm(signum: int, frame: Any) -> None:
    if _IN_TASK:
        raise Interrupted(signum)
    os._exit(128 + signum)  # idle in the pool's loop: nothing to clean up, no traceback


def _init_worker() -> None:
    # Ctrl-C in a terminal signals the whole group: the main process alone decides, then terminates the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The pool's terminate() sends SIGTERM: unwind as an interrupt, so train() removes the run it created.
    signal.signal(signal.SIGTERM, _worker_sigterm)


def _quietly(fn: Any, job: Any) -> Any:
    """``fn(job)`` in a worker; an interrupt ends the worker without a traceback (its run already cleaned up)."""
    global _IN_TASK
    _IN_TASK = True
    try:
        return fn(job)
    except KeyboardInterrupt:
        sys.stderr.flush()
        os._exit(128 + signal.SIGTERM)
    finally:
        _IN_TASK = False


def _train_and_test_job(job: tuple[str, Any, Path, int, TestWorlds, list[str]]) -> dict[str, Any]:
    return _quietly(_train_and_test, job)  # type: ignore[no-any-return]


def _score_reference_job(job: tuple[str, TestWorlds]) -> tuple[str, list[dict[str, Any]]]:
    return _quietly(_score_reference, job)  # type: ignore[no-any-return]


def _train_and_test(job: tuple[str, Any, Path, int, TestWorlds, list[str]]) -> dict[str, Any]:
    """Worker: train one seed, then score its kept policy on the test worlds (``test.json``)."""
    algo, cfg, out, seed, worlds, argv = job
    import dataclasses

    from suspension.controllers.sac import SacController
    from suspension.training.train import train

    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, seed=seed))
    t0 = time.perf_counter()
    result = train(algo, cfg, out, argv=argv, progress=False)
    wall = time.perf_counter() - t0
    path = kept_model(out)
    rows = score_controller(SacController(str(path)), worlds)
    record = {"seed": seed, "policy": str(path), "wall_s": wall, "worlds": worlds.text(), "rows": rows}
    (out / "test.json").write_text(json.dumps(record, indent=2))
    return {"seed": seed, "summary": result.summary(), **record}


def _score_reference(job: tuple[str, TestWorlds]) -> tuple[str, list[dict[str, Any]]]:
    from suspension.controllers import make

    name, worlds = job
    return name, score_controller(make(name), worlds)


def run_seeds(
    algo: str,
    cfg: Any,
    out: Path,
    seeds: Sequence[int],
    *,
    jobs: int = 1,
    worlds: TestWorlds | None = None,
    argv: list[str] | None = None,
    backend: str = "local",
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Train and test every seed (``jobs`` at a time, one process each), score the references, aggregate.

    Args:
        algo: The algorithm.
        cfg: The run configuration (its seed replaced by each of ``seeds``).
        out: The several-seed run's directory (``seed_<k>/`` per seed).
        seeds: The seeds.
        jobs: Seeds trained at once (local backend; Ray schedules by its cluster's CPUs, one per seed).
        worlds: The test worlds (default: the protocol's first 20).
        argv: The command line, recorded in each run.
        backend: ``local`` (a process pool) or ``ray`` (each seed and each reference a Ray task, one CPU
            each; the same results as the local pool, as every task is seeded and independent). On a
            cluster of several machines ``out`` must be a path every node shares.
        ray_address: An existing Ray cluster (``HOST:PORT``); None starts a local instance.

    Returns:
        The summary written to ``summary.json`` (:func:`aggregate`).
    """
    import multiprocessing as mp

    worlds = worlds or TestWorlds(protocol=cfg.env.protocol)
    out.mkdir(parents=True, exist_ok=True)
    train_jobs = [(algo, cfg, out / f"seed_{s}", s, worlds, argv or []) for s in seeds]
    refs: dict[str, list[dict[str, Any]]] = {}
    runs: list[dict[str, Any]] = []
    where = "as Ray tasks" if backend == "ray" else f"{jobs} at a time"
    _say(f"{len(seeds)} seed(s) of {algo}, {where}; then each kept policy on the {worlds.text()}")
    if backend == "ray":
        runs, refs = _run_ray(train_jobs, worlds, jobs, ray_address)
        return _finish(algo, runs, refs, worlds, out, seeds)
    ctx = mp.get_context("forkserver")
    # SIGTERM unwinds like Ctrl-C, so leaving the pool's block terminates (and joins) every worker.
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_interrupted) if main else None
    try:
        with ctx.Pool(processes=max(1, jobs), maxtasksperchild=1, initializer=_init_worker) as pool:
            ref_async = [pool.apply_async(_score_reference_job, ((name, worlds),)) for name in REFERENCES]
            for res in pool.imap_unordered(_train_and_test_job, train_jobs):
                runs.append(res)
                k = sum(r["crossed"] for r in res["rows"])
                _say(f"seed {res['seed']}: trained and tested in {res['wall_s']:.0f} s, {k}/{len(res['rows'])} crossed")
            for a in ref_async:
                name, rows = a.get()
                refs[name] = rows
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
    return _finish(algo, runs, refs, worlds, out, seeds)


def _run_ray(
    train_jobs: list[Any], worlds: TestWorlds, jobs: int, address: str | None
) -> tuple[list[dict[str, Any]], dict[str, list[dict[str, Any]]]]:
    """The seeds and the references as Ray tasks, one CPU each (without ``address``: a local instance)."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--backend ray needs Ray: pip install 'suspension[ray]'") from None
    from suspension.evaluation.parallel import check_ray_address

    if address:
        check_ray_address(address)
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=max(1, jobs), include_dashboard=False, log_to_driver=False)
    try:
        train_task = ray.remote(num_cpus=1)(_train_and_test)
        ref_task = ray.remote(num_cpus=1)(_score_reference)
        ref_refs = [ref_task.remote((name, worlds)) for name in REFERENCES]
        pending = [train_task.remote(job) for job in train_jobs]
        runs = []
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            res = ray.get(ready[0])
            runs.append(res)
            k = sum(r["crossed"] for r in res["rows"])
            _say(f"seed {res['seed']}: trained and tested in {res['wall_s']:.0f} s, {k}/{len(res['rows'])} crossed")
        refs = dict(ray.get(ref_refs))
    finally:
        ray.shutdown()
    return runs, refs


def _finish(
    algo: str,
    runs: list[dict[str, Any]],
    refs: dict[str, list[dict[str, Any]]],
    worlds: TestWorlds,
    out: Path,
    seeds: Sequence[int],
) -> dict[str, Any]:
    runs.sort(key=lambda r: r["seed"])
    summary = aggregate(algo, runs, refs, worlds)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "summary.md").write_text(summary_markdown(summary) + "\n")
    from suspension.training.plots import plot_seed_curves

    if plot_seed_curves([out / f"seed_{s}" for s in seeds], out / "learning_curves_seeds.png") is None:
        _say("not written: learning_curves_seeds.png: no seed has two periodic evaluations, a curve needs two")
    return summary


def by_seed(rows: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Test rows keyed by episode seed, in the shape :func:`suspension.evaluation.stats.paired` takes."""
    return {int(r["seed"]): {**r, "success": r["crossed"]} for r in rows}


def seed_record(rows: list[dict[str, Any]], refs: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """One seed's test result: success, mean peak over crossings, paired differences to the references, targets."""
    from suspension.evaluation.stats import mean_interval, paired

    n = len(rows)
    crossed = [r["peak_pitch_deg"] for r in rows if r["crossed"]]
    failures: dict[str, int] = {}
    for r in rows:
        if not r["crossed"]:
            failures[r["outcome"]] = failures.get(r["outcome"], 0) + 1
    rec: dict[str, Any] = {
        "crossed": len(crossed),
        "worlds": n,
        "success": len(crossed) / n if n else 0.0,
        "failures": failures,
        "mean_peak_pitch_deg": float(np.mean(crossed)) if crossed else math.nan,
        "peak_pitch_interval": list(_iv(mean_interval(crossed))),
        "max_peak_roll_deg": max((r["peak_roll_deg"] for r in rows if r["crossed"]), default=math.nan),
    }
    mine = by_seed(rows)
    for name, ref in refs.items():
        d = paired("policy", name, mine, by_seed(ref), "peak_pitch_deg")
        rec[f"minus_{name}"] = {
            "mean": d.difference.mean,
            "interval": [d.difference.low, d.difference.high],
            "shared": d.difference.n,
            "excluded": d.excluded,
        }
    floors = [r.get("floor_deg", math.nan) for r in rows]
    rec["floor_deg"] = float(np.mean(floors)) if floors else math.nan
    rec["peak_target_deg"] = FLOOR_FACTOR * rec["floor_deg"]
    rec["meets_success"] = rec["success"] >= SUCCESS_TARGET
    mean = rec["mean_peak_pitch_deg"]
    rec["meets_peak"] = bool(math.isfinite(mean) and mean <= rec["peak_target_deg"])
    pid = rec.get("minus_pid", {}).get("mean", math.nan)
    rec["at_or_below_pid"] = bool(math.isfinite(pid) and pid <= 0.0)
    return rec


def _iv(i: Any) -> tuple[float, float]:
    return (i.low, i.high)


def rliable_aggregate(matrix: np.ndarray) -> dict[str, Any]:
    """IQM of peak pitch over the crossings and the success rate, with rliable's stratified-bootstrap intervals.

    Args:
        matrix: Peak pitch, shape (seeds, worlds), NaN where the episode did not cross.
    """
    import warnings

    from scipy.stats import trim_mean

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rliable/arch deprecation chatter
        from rliable import library as rly

        def iqm(x: np.ndarray) -> np.ndarray:
            v = x[np.isfinite(x)]
            return np.array([trim_mean(v, 0.25) if v.size else np.nan])

        def success(x: np.ndarray) -> np.ndarray:
            return np.array([np.mean(np.isfinite(x))])

        out: dict[str, Any] = {}
        for name, fn in (("iqm_peak_pitch_deg", iqm), ("success", success)):
            # arch draws from numpy's global generator here whatever random_state says: seed both.
            np.random.seed(BOOTSTRAP_SEED)  # noqa: NPY002 - arch reads the legacy global state
            point, interval = rly.get_interval_estimates(
                {"x": matrix}, fn, reps=BOOTSTRAP_REPS, random_state=np.random.RandomState(BOOTSTRAP_SEED)
            )
            bounds = [float(v) for v in interval["x"][:, 0]]
            if matrix.shape[0] < 2:
                # The bootstrap resamples seeds within each world: one seed gives a zero-width interval, which
                # would read as certainty. No interval is stated instead.
                bounds = [math.nan, math.nan]
            out[name] = {"value": float(point["x"][0]), "interval": bounds}
    return out


def aggregate(
    algo: str, runs: list[dict[str, Any]], refs: dict[str, list[dict[str, Any]]], worlds: TestWorlds
) -> dict[str, Any]:
    """The summary of several seeds: per seed (:func:`seed_record`), the references, rliable's aggregate, targets."""
    per_seed = {
        str(r["seed"]): {**seed_record(r["rows"], refs), "wall_s": r["wall_s"], "policy": r["policy"]} for r in runs
    }
    matrix = np.array([[row["peak_pitch_deg"] if row["crossed"] else np.nan for row in r["rows"]] for r in runs])
    references = {}
    for name, rows in refs.items():
        crossed = [r["peak_pitch_deg"] for r in rows if r["crossed"]]
        references[name] = {
            "crossed": len(crossed),
            "worlds": len(rows),
            "mean_peak_pitch_deg": float(np.mean(crossed)) if crossed else math.nan,
            "rows": rows,
        }
        if crossed:
            from scipy.stats import trim_mean

            # The references' interquartile mean over their crossings, for the IQM column beside them.
            references[name]["iqm_text"] = f"{float(trim_mean(crossed, 0.25)):.2f}"
    met = [s for s, rec in per_seed.items() if rec["meets_success"] and rec["meets_peak"]]
    return {
        "algo": algo,
        "worlds": worlds.text(),
        "split": splits.describe(),
        "seeds": per_seed,
        "references": references,
        "aggregate": rliable_aggregate(matrix) if len(runs) else {},
        "targets": {
            "success": SUCCESS_TARGET,
            "floor_factor": FLOOR_FACTOR,
            "seeds_meeting": len(met),
            "seeds": len(per_seed),
        },
    }


def summary_markdown(summary: dict[str, Any]) -> str:
    """The summary as a markdown table with its caption lines."""
    lines = [
        f"{summary['algo'].upper()} on the {summary['worlds']} ({summary['split']})",
        "",
        "| seed | kept at step | crossed | failures | mean peak pitch deg [95%] | minus pid deg [95%] "
        "| minus passive deg [95%] | max roll deg | wall min | targets |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for seed, r in summary["seeds"].items():
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items()) or "-"
        ok = "met" if r["meets_success"] and r["meets_peak"] else "MISSED"
        lines.append(
            f"| {seed} | {_kept_text(r['policy'])} | {r['crossed']}/{r['worlds']} | {fails} "
            f"| {interval_text(r['mean_peak_pitch_deg'], r['peak_pitch_interval'])} "
            f"| {_fmt_d(r.get('minus_pid'))} | {_fmt_d(r.get('minus_passive'))} | {r['max_peak_roll_deg']:.2f} "
            f"| {r['wall_s'] / 60:.1f} | {ok} |"
        )
    for name, r in summary["references"].items():
        lines.append(
            f"| {name} | | {r['crossed']}/{r['worlds']} | | {r['mean_peak_pitch_deg']:.2f} | | | | | reference |"
        )
    agg = summary["aggregate"]
    if agg:
        i, s = agg["iqm_peak_pitch_deg"], agg["success"]
        one = len(summary["seeds"]) < 2  # a run recorded before one seed's interval was left out
        i_text = interval_text(i["value"], _NO_INTERVAL if one else i["interval"])
        s_text = interval_text(s["value"], _NO_INTERVAL if one else s["interval"])
        lines += ["", f"rliable over seeds x worlds: IQM peak pitch {i_text} deg (crossings only), success {s_text}"]
    t = summary["targets"]
    lines.append(
        f"targets per seed: success >= {t['success']:.0%} and mean peak pitch <= {t['floor_factor']:g} x the "
        f"worlds' floor: {t['seeds_meeting']}/{t['seeds']} seeds"
    )
    return "\n".join(lines)


def compare_markdown(summaries: dict[str, dict[str, Any]]) -> str:
    """Several algorithms' several-seed summaries side by side (rliable's IQM and success, targets met)."""
    lines = [
        "| run | algorithm | seeds | kept their untrained start | kept at step (median) | wall min per seed (median) "
        "| IQM peak pitch deg [95%] | success [95%] | seeds meeting the targets |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    worlds = set()
    for raw, s in summaries.items():
        worlds.add(s["worlds"])
        agg = s.get("aggregate") or {}
        i, k = agg.get("iqm_peak_pitch_deg"), agg.get("success")
        t = s["targets"]
        rows = list(s["seeds"].values())
        steps = [x for x in (kept_at(r["policy"]) for r in rows) if x is not None]
        walls = [float(r["wall_s"]) / 60.0 for r in rows if "wall_s" in r]
        lines.append(
            f"| {raw} | {s['algo'].upper()} | {len(rows)} "
            f"| {sum(kept_at(r['policy']) == 1 for r in rows)}/{len(rows)} "
            f"| {f'{float(np.median(steps)):,.0f}' if steps else '-'} "
            f"| {f'{float(np.median(walls)):.1f}' if walls else '-'} "
            f"| {interval_text(i['value'], _NO_INTERVAL if len(rows) < 2 else i['interval']) if i else '-'} "
            f"| {interval_text(k['value'], _NO_INTERVAL if len(rows) < 2 else k['interval']) if k else '-'} "
            f"| {t['seeds_meeting']}/{t['seeds']} |"
        )
    refs = next(iter(summaries.values()))["references"] if summaries else {}
    for name, r in refs.items():
        lines.append(
            f"| {name} | reference | - | - | - | - | {r.get('iqm_text', '-')} (mean {r['mean_peak_pitch_deg']:.2f}) "
            f"| {r['crossed']}/{r['worlds']} | |"
        )
    caption = "; ".join(sorted(worlds))
    if len(worlds) > 1:
        caption += " (DIFFERENT test worlds: not comparable)"
    return f"Several-seed runs on the {caption}\n\n" + "\n".join(lines)


def kept_at(policy: str | Path) -> int | None:
    """The timestep of a kept ``best_model.zip`` (from its ``best_model.json``; 1: the untrained start), or None."""
    meta = Path(policy).with_suffix(".json")
    if Path(policy).name != "best_model.zip" or not meta.is_file():
        return None
    try:
        return int(json.loads(meta.read_text())["timesteps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _kept_text(policy: str | Path) -> str:
    step = kept_at(policy)
    if step is None:
        return "final"
    return "start (untrained)" if step <= 1 else f"{step:,}"


_NO_INTERVAL = (math.nan, math.nan)
"""The interval of an aggregate over one seed: none (rliable's bootstrap resamples seeds)."""


def interval_text(v: float, iv: Sequence[float]) -> str:
    """``v [low, high]`` to two decimals; ``-`` for no value, and no interval where none was estimated (one seed)."""
    if not math.isfinite(v):
        return "-"
    if not all(math.isfinite(x) for x in iv):
        return f"{v:.2f} (one seed: no interval)"
    return f"{v:.2f} [{iv[0]:.2f}, {iv[1]:.2f}]"


def _fmt_d(d: dict[str, Any] | None) -> str:
    if not d or not math.isfinite(d["mean"]):
        return "-"
    return interval_text(d["mean"], d["interval"])


def ship(run: Path, dest: Path | None = None) -> list[Path]:
    """Copy a tested run's kept policy and its metadata into the package as the shipped SAC policy.

    ``sac_step.json`` is the run's own record: ``best_model.json`` (the command, the seed split, the
    configuration and the validation evaluation that kept it) or, without a kept model, ``config.json``,
    plus the run's ``test.json``.

    Returns:
        The two files written.
    """
    from suspension.controllers.sac import SHIPPED_POLICY, shipped_policy_path
    from suspension.outputs import atomic_write

    dest = dest or shipped_policy_path().parent
    policy = kept_model(run)
    meta_src = run / "best_model.json" if policy.name == "best_model.zip" else run / "config.json"
    meta = json.loads(meta_src.read_text())
    command = meta.get("command")
    if isinstance(command, list):
        meta["command"] = " ".join(command)
    meta["seed"] = int(meta["config"]["train"]["seed"])
    meta["kept"] = policy.name
    meta["test"] = json.loads((run / "test.json").read_text())
    zip_path, json_path = dest / SHIPPED_POLICY, dest / Path(SHIPPED_POLICY).with_suffix(".json").name
    atomic_write(zip_path, policy.read_bytes())
    atomic_write(json_path, json.dumps(meta, indent=2) + "\n")
    return [zip_path, json_path]


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)
