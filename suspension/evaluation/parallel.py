"""Run many independent episodes serially, on local processes, or on a Ray cluster.

An episode is a :class:`Job` (controller name and options, scenario, seed) and
depends on nothing else: the closed loop is reset to the keyframe and the
controller is reset with the seed, so a job's metrics are the same bit for bit
whichever backend runs it and in whatever order. Workers keep the controllers
and closed loops they built (keyed by what built them) so that a sweep does not
recompile the model or reload a policy for every episode.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from suspension.controllers import Controller, fingerprint, make
from suspension.controllers.base import label
from suspension.evaluation.harness import Episode, run_episode
from suspension.settings import SettingsError, check_choice, check_range
from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.scenario import Scenario

BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class Job:
    """One episode to run."""

    controller: str
    scenario: Scenario
    seed: int
    controller_kwargs: tuple[tuple[str, Any], ...] = field(default_factory=tuple)
    """Factory options as sorted (key, value) pairs, so a job is hashable."""
    keep_episode: bool = False
    """Send the whole episode (trace, joint positions) back, not only its metrics (``run --jobs --out``)."""


@dataclass(frozen=True)
class JobResult:
    """A job and the metrics of its episode (traces stay in the worker)."""

    job: Job
    metrics: dict[str, Any]
    label: str = ""
    """How results name the controller (a loaded policy's algorithm and file, else its name)."""
    episode: Episode | None = None
    """The whole episode, when the job asked to keep it."""
    actuation: str = "servo"
    """The controller's actuation (which plant the episode ran on)."""


_CONTROLLERS: dict[tuple[str, tuple[tuple[str, Any], ...], str], Controller] = {}
_LOOPS: dict[tuple[Scenario, str, Any], ClosedLoop] = {}


def run_job(job: Job) -> JobResult:
    """Run one job in this process (the worker function of every backend)."""
    ep, ctrl = run_job_episode(job)
    kept = ep if job.keep_episode else None
    return JobResult(job=job, metrics=ep.metrics, label=label(ctrl), episode=kept, actuation=ctrl.actuation)


def run_job_episode(job: Job) -> tuple[Episode, Controller]:
    """The episode of ``job`` (trace included) and its controller, with this process's cached controllers and loops."""
    # The files the controller reads are in the key: a retuned YAML builds a new controller, not the cached one.
    key = (job.controller, job.controller_kwargs, repr(fingerprint(job.controller, **dict(job.controller_kwargs))))
    ctrl = _CONTROLLERS.get(key)
    if ctrl is None:
        ctrl = _CONTROLLERS[key] = make(job.controller, **dict(job.controller_kwargs))
    terrain = job.scenario.build_terrain(job.seed)
    lkey = (job.scenario, ctrl.actuation, terrain)
    loop = _LOOPS.get(lkey)
    if loop is None:
        if len(_LOOPS) > 32:  # seeded terrains make new keys every episode: keep memory bounded
            _LOOPS.clear()
        loop = _LOOPS[lkey] = build_loop(job.scenario, ctrl.actuation, job.seed)
    return run_episode(ctrl, job.scenario, job.seed, loop), ctrl


def _init_worker() -> None:
    # One thread per worker: the workers are the parallelism.
    os.environ["OMP_NUM_THREADS"] = "1"
    # Only if a learned controller already loaded it: importing torch costs a second per worker.
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def run_jobs(
    jobs: Sequence[Job],
    *,
    jobs_n: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    on_result: Callable[[JobResult], None] | None = None,
    worker: Callable[[Job], JobResult] | None = None,
) -> list[JobResult]:
    """Run ``jobs`` and return their results in the order given.

    Args:
        jobs: The episodes.
        jobs_n: Parallel workers (local processes, or Ray CPUs of a local Ray instance).
        backend: ``"local"`` (serial for 1, a process pool otherwise) or ``"ray"``.
        ray_address: Address of an existing Ray cluster; ``None`` starts a local instance.
        on_result: Called as each result arrives (progress).
        worker: The function that runs one job (default :func:`run_job`; a module-level function,
            so that worker processes can find it).
    """
    work = run_job if worker is None else worker
    check_choice("backend", backend, BACKENDS)
    check_range("jobs", jobs_n, 1, 256)
    results: list[JobResult | None] = [None] * len(jobs)

    def done(i: int, r: JobResult) -> None:
        results[i] = r
        if on_result is not None:
            on_result(r)

    if backend == "ray":
        if worker is not None:
            raise ValueError("the ray backend runs run_job only")
        _run_ray(jobs, jobs_n, ray_address, done)
    elif jobs_n == 1:
        for i, job in enumerate(jobs):
            done(i, work(job))
    else:
        _run_pool(jobs, jobs_n, work, done)
    return [r for r in results if r is not None]


def _init_pool_worker() -> None:
    _init_worker()
    # A terminal's Ctrl-C reaches every process of the group: the main process alone handles it (below).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _run_pool(
    jobs: Sequence[Job], jobs_n: int, work: Callable[[Job], JobResult], done: Callable[[int, JobResult], None]
) -> None:
    """The jobs on a local process pool; an interrupt (SIGINT, or SIGTERM) ends every worker at once.

    Leaving the executor's ``with`` block on an interrupt would wait for every queued job (the sweep ran on for
    minutes after Ctrl-C): the queued ones are cancelled and the running workers terminated instead, with
    further signals ignored until they are gone (a second Ctrl-C no longer interrupts the cleanup).
    """
    import multiprocessing as mp
    from concurrent.futures import as_completed

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_interrupt) if main else None
    # fork: workers start in milliseconds and inherit the imported modules.
    pool = ProcessPoolExecutor(max_workers=jobs_n, mp_context=mp.get_context("fork"), initializer=_init_pool_worker)
    try:
        futures = {pool.submit(work, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            done(futures[fut], fut.result())
    except BaseException:
        interrupt = signal.getsignal(signal.SIGINT)
        if main:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            # The executor has no public way to stop running workers before Python 3.14's terminate_workers().
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
        finally:
            if main:
                signal.signal(signal.SIGINT, interrupt)
        raise
    else:
        pool.shutdown(wait=True)
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)


RAY_CONNECT_TIMEOUT = 5.0
"""Seconds to wait for a Ray cluster's port to answer before giving up (Ray itself retries for minutes)."""


def check_ray_address(address: str, timeout: float = RAY_CONNECT_TIMEOUT) -> None:
    """Raise :class:`SettingsError` unless something listens at ``address`` (``HOST:PORT`` or ``ray://HOST:PORT``).

    ``auto`` (Ray finds the local cluster) is left to Ray. The check is one TCP connection, bounded by ``timeout``.
    """
    if address == "auto":
        return
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise SettingsError(
            f"--ray-address {address!r}: expected HOST:PORT with a port 1 to 65535 (e.g. 127.0.0.1:6379), "
            "ray://HOST:PORT or auto"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise SettingsError(
            f"--ray-address {address}: no Ray cluster answers there within {timeout:g} s "
            f"({exc.strerror or exc}); start one (ray start --head) or drop --ray-address to start a local instance"
        ) from None


def _run_ray(jobs: Sequence[Job], jobs_n: int, address: str | None, done: Callable[[int, JobResult], None]) -> None:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--backend ray needs Ray: pip install 'suspension[ray]'") from None
    if address and not ray.is_initialized():
        check_ray_address(address)
    started = False
    if not ray.is_initialized():
        if address:
            try:
                ray.init(address=address, log_to_driver=False)
            except (ConnectionError, RuntimeError) as exc:  # a port that answers but is no Ray cluster
                raise SettingsError(
                    f"--ray-address {address}: not a Ray cluster ({str(exc).splitlines()[0]})"
                ) from None
        else:
            ray.init(num_cpus=jobs_n, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_ray_job)
        pending = {remote.remote(job): i for i, job in enumerate(jobs)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                done(pending.pop(ref), ray.get(ref))
    finally:
        if started:
            ray.shutdown()


def _ray_job(job: Job) -> JobResult:
    _init_worker()
    return run_job(job)
