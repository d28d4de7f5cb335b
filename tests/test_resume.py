"""A sweep killed part-way (SIGKILL) and resumed gives the uninterrupted run's tables, bit for bit."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from suspension.evaluation.cli import main
from suspension.evaluation.parallel import Job, JobResult
from suspension.evaluation.sweep import job_key, load_result, save_result
from suspension.task.scenario import Scenario

SWEEP = ["sweep", "step_height=0.05:0.20:0.05", "--controller", "passive", "--seeds", "2", "--no-progress"]
TOTAL = 4 * 2


def _env() -> dict[str, str]:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_killed_sweep_resumes_to_the_uninterrupted_tables(tmp_path, capsys):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main([*SWEEP, "--out", str(whole)]) == 0
    whole_out = capsys.readouterr().out
    assert len(list((whole / "episodes").glob("*.json"))) == TOTAL

    proc = subprocess.Popen(
        [sys.executable, "-m", "suspension.evaluation.cli", *SWEEP, "--out", str(killed)],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    episodes = killed / "episodes"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if episodes.is_dir() and len(list(episodes.glob("*.json"))) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = len(list(episodes.glob("*.json")))
    assert proc.returncode == -signal.SIGKILL
    assert 0 < finished < TOTAL, f"the kill came too late or too early: {finished} of {TOTAL} episodes"
    assert not (killed / "sweep.md").exists()
    assert not list(episodes.glob(".*")), "a killed atomic write left a temporary file behind"

    assert main([*SWEEP, "--out", str(killed), "--resume"]) == 0
    assert capsys.readouterr().out == whole_out
    assert (killed / "sweep.md").read_bytes() == (whole / "sweep.md").read_bytes()
    for f in (whole / "episodes").glob("*.json"):
        a, b = f.read_text(), (episodes / f.name).read_text()
        # Wall-clock controller timing is the one thing two runs may differ in.
        strip = [line for line in a.split(", ") if "ctrl_time" not in line]
        assert strip == [line for line in b.split(", ") if "ctrl_time" not in line]


def test_resume_runs_only_what_is_missing(tmp_path, capsys):
    out = tmp_path / "s"
    assert main([*SWEEP, "--out", str(out)]) == 0
    first = capsys.readouterr().out
    files = sorted((out / "episodes").glob("*.json"))
    files[0].unlink()
    # Tamper with one finished episode: resume must read it back, not rerun it.
    doc = files[1].read_text()
    files[1].write_text(doc.replace('"peak_pitch_deg": ', '"peak_pitch_deg": 1', 1))
    assert main([*SWEEP, "--out", str(out), "--resume"]) == 0
    second = capsys.readouterr().out
    assert second != first  # the tampered value was read back
    assert files[0].exists()  # the missing one was run and written


def test_job_key_and_round_trip(tmp_path):
    a = Job("passive", Scenario(step_height=0.1), 3)
    assert job_key(a) == job_key(Job("passive", Scenario(step_height=0.1), 3))
    assert job_key(a) != job_key(Job("passive", Scenario(step_height=0.1), 4))
    assert job_key(a) != job_key(Job("pid", Scenario(step_height=0.1), 3))
    assert job_key(a) != job_key(Job("passive", Scenario(step_height=0.1, friction=0.9), 3))
    metrics = {"peak_pitch_deg": 0.1 + 0.2, "nan": float("nan"), "success": True, "outcome": "crossed"}
    save_result(tmp_path, JobResult(a, metrics, "passive"))
    back = load_result(tmp_path, a)
    assert (
        back is not None and back.metrics["peak_pitch_deg"] == 0.1 + 0.2 and back.metrics["nan"] != back.metrics["nan"]
    )
    (tmp_path / f"{job_key(a)}.json").write_text('{"key": "x", "metr')
    assert load_result(tmp_path, a) is None


def test_resume_needs_out(capsys):
    assert main([*SWEEP, "--resume"]) == 2
    assert "--resume needs --out DIR" in capsys.readouterr().err


@pytest.mark.parametrize("jobs", ["2"])
def test_parallel_sweep_writes_every_episode(tmp_path, jobs, capsys):
    assert main([*SWEEP, "--out", str(tmp_path), "--jobs", jobs]) == 0
    assert len(list((tmp_path / "episodes").glob("*.json"))) == TOTAL


def _retune(path: Path, factor: float) -> None:
    """Scale the PID's pitch gain ``kp`` in a copy of its YAML (what a retuning does)."""
    lines = path.read_text().splitlines()
    out = [f"kp: {float(line.split(':')[1]) * factor!r}" if line.startswith("kp:") else line for line in lines]
    assert out != lines
    path.write_text("\n".join(out) + "\n")


def test_a_retuned_yaml_reruns_its_episodes(tmp_path, monkeypatch, capsys):
    import shutil

    from suspension.controllers import pid

    # The shipped YAML, edited in place as a tuner would (a copy, so the repository is untouched).
    config = tmp_path / "pid.yaml"
    shutil.copy(pid.DEFAULT_CONFIG, config)
    monkeypatch.setattr(pid, "DEFAULT_CONFIG", config)
    sweep = ["sweep", "step_height=0.2", "--controller", "pid", "--seeds", "1", "--no-progress"]
    out = tmp_path / "s"
    assert main([*sweep, "--out", str(out)]) == 0
    before = capsys.readouterr().out
    stale = {f.name for f in (out / "episodes").glob("*.json")}
    _retune(config, 3.0)
    assert main([*sweep, "--out", str(out), "--resume"]) == 0
    resumed = capsys.readouterr().out
    assert main([*sweep, "--out", str(tmp_path / "fresh")]) == 0
    fresh = capsys.readouterr().out
    assert {f.name for f in (out / "episodes").glob("*.json")} - stale, "the retuned episode was not rerun"
    assert resumed == fresh != before


def test_the_key_holds_the_files_a_controller_reads(tmp_path):
    import shutil

    from suspension.controllers import pid
    from suspension.controllers.sac import shipped_policy_path

    config = tmp_path / "pid.yaml"
    shutil.copy(pid.DEFAULT_CONFIG, config)
    job = Job("pid", Scenario(), 0, (("config", str(config)),))
    key = job_key(job)
    _retune(config, 1.01)
    assert job_key(job) != key
    # A policy: its zip and the metadata beside it are hashed (retrained or re-described, it reruns).
    policy = tmp_path / "sac_step.zip"
    shutil.copy(shipped_policy_path(), policy)
    shutil.copy(shipped_policy_path().with_suffix(".json"), policy.with_suffix(".json"))
    job = Job("sac", Scenario(), 0, (("policy", str(policy)),))
    key = job_key(job)
    policy.write_bytes(policy.read_bytes() + b"\0")
    assert job_key(job) != key
    key = job_key(job)
    policy.with_suffix(".json").write_text(policy.with_suffix(".json").read_text() + " ")
    assert job_key(job) != key
