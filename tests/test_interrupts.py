"""SIGTERM and SIGINT end a parallel command's every worker process (none is left running)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _processes() -> dict[int, tuple[int, str, str]]:
    """pid -> (parent pid, state, start time) of every process, from /proc."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        out[int(d.name)] = (int(fields[1]), fields[0], fields[19])
    return out


def _descendants(root: int) -> dict[int, str]:
    """pid -> start time of every process below ``root`` (the start time tells a reused pid apart)."""
    table, found, frontier = _processes(), set(), {root}
    while frontier:
        frontier = {p for p, (parent, _, _) in table.items() if parent in frontier} - found
        found |= frontier
    return {p: table[p][2] for p in found}


def _survivors(before: dict[int, str]) -> list[int]:
    table = _processes()
    return [p for p, start in before.items() if p in table and table[p][2] == start and table[p][1] != "Z"]


def _default_sigint() -> None:
    # A shell's background job (`pytest &`, nohup) starts with SIGINT ignored, and a child inherits that: Python
    # then never raises KeyboardInterrupt. A terminal's Ctrl-C reaches a foreground command, which has the default.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(
    cmd: list[str], sig: int, ready, log: Path, timeout: float = 180.0
) -> tuple[subprocess.Popen, dict[int, str]]:
    """Start ``cmd`` in its own session, wait for ``ready(descendants)``, signal the session (a terminal's Ctrl-C
    reaches the whole group) or, for SIGTERM, the command alone (what ``kill PID`` does).

    stderr goes to ``log``, a file: a pipe would stay open in any surviving worker and hang the test.
    """
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc")
    with log.open("w") as err:
        proc = subprocess.Popen(
            cmd,
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=err,
            start_new_session=True,
            preexec_fn=_default_sigint,
        )
    deadline = time.monotonic() + timeout
    kids: dict[int, str] = {}
    while time.monotonic() < deadline and proc.poll() is None:
        kids = _descendants(proc.pid)
        if ready(kids):
            break
        time.sleep(0.1)
    assert proc.poll() is None, f"the command ended before it could be interrupted: {log.read_text()}"
    kids = _descendants(proc.pid)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    return proc, kids


def _ended(proc: subprocess.Popen, kids: dict[int, str], log: Path) -> tuple[int, str]:
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        for p in _survivors(kids):
            os.kill(p, signal.SIGKILL)
        pytest.fail(f"the command did not exit within 60 s of the signal: {log.read_text()}")
    # Orphans are reparented: look for the workers seen before the signal, not for children now.
    deadline = time.monotonic() + 10
    while _survivors(kids) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _survivors(kids)
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, f"{len(left)} worker process(es) survived: {left}"
    return proc.returncode, log.read_text()


@pytest.mark.parametrize(
    ("sig", "phase"),
    [(signal.SIGTERM, "training"), (signal.SIGINT, "references")],
    ids=["SIGTERM-while-training", "SIGINT-while-scoring-references"],
)
def test_an_interrupted_training_of_seeds_leaves_no_worker(tmp_path, sig, phase):
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "suspension.training.cli", "--algo", "sac", "--seeds", "0-1", "--jobs", "2"]
    cmd += ["--timesteps", "20000", "--test-episodes", "1", "--out", str(out)]
    log = tmp_path / "stderr.txt"
    if phase == "training":  # both seeds train (their directories exist) under their workers
        proc, kids = _interrupt(cmd, sig, lambda k: len(k) >= 3 and len(list(out.glob("seed_*"))) == 2, log)
    else:  # the workers score the references first (the forkserver, its resource tracker, two workers)
        proc, kids = _interrupt(cmd, sig, lambda k: len(k) >= 4, log)
    assert len(kids) >= 3  # the forkserver and two workers at least
    code, err = _ended(proc, kids, log)
    assert code == 128 + sig, err
    assert "every worker stopped" in err and "Traceback" not in err, err
    assert not list(out.glob("seed_*")), "an unfinished seed's directory was left"


def test_ctrl_c_on_a_parallel_sweep_ends_at_once_and_keeps_its_episodes(tmp_path):
    out = tmp_path / "sweep"
    episodes = out / "episodes"
    cmd = [sys.executable, "-m", "suspension.evaluation.cli", "sweep", "step_height=0.05:0.30:0.05"]
    cmd += ["--controller", "passive", "--seeds", "12", "--jobs", "2", "--no-progress", "--out", str(out)]
    log = tmp_path / "stderr.txt"
    proc, kids = _interrupt(cmd, signal.SIGINT, lambda k: len(list(episodes.glob("*.json"))) >= 2, log)
    t0 = time.monotonic()
    try:
        proc.wait(timeout=20)  # 72 episodes: the rest would take minutes
    except subprocess.TimeoutExpired:
        pass
    waited = time.monotonic() - t0
    code, err = _ended(proc, kids, log)
    assert waited < 20, f"the sweep ran on for {waited:.0f} s after Ctrl-C"
    assert code == 130 and "Traceback" not in err, err
    kept = len(list(episodes.glob("*.json")))
    assert 0 < kept < 72
    assert "nothing was written" not in err
    assert f"{kept} finished episodes are kept in {episodes}" in err and "--resume" in err, err
