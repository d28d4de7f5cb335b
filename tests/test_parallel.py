"""Serial, local processes and Ray give the same numbers for the same seeds."""

import importlib.util
import json

import pytest

from suspension.evaluation.cli import main
from suspension.evaluation.parallel import Job, run_jobs
from suspension.evaluation.sweep import Sweep, SweepError
from suspension.task.scenario import Scenario


def jobs():
    scen = Scenario(step_height=0.15, approach=0.8, imu_noise="bmi088")
    out = []
    for h in (0.1, 0.2):
        s = Scenario(step_height=h, approach=scen.approach, imu_noise=scen.imu_noise)
        out += [Job(c, s, seed) for c in ("passive",) for seed in (0, 1)]
    return out


def strip(results):
    return [{k: v for k, v in r.metrics.items() if not k.startswith("ctrl_time")} for r in results]


def test_serial_and_two_processes_agree():
    serial = run_jobs(jobs(), jobs_n=1)
    parallel = run_jobs(jobs(), jobs_n=2)
    assert [r.job for r in serial] == [r.job for r in parallel] == jobs()
    assert strip(serial) == strip(parallel)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is an optional extra")
def test_ray_agrees_with_serial():
    serial = run_jobs(jobs(), jobs_n=1)
    on_ray = run_jobs(jobs(), jobs_n=2, backend="ray")
    assert strip(serial) == strip(on_ray)


def test_sweep_parsing():
    assert Sweep.parse("step_height=0.2:0.3:0.05").values == (0.2, 0.25, 0.3)
    assert Sweep.parse("imu_noise=ideal,bmi088").values == ("ideal", "bmi088")
    assert Sweep.parse("friction=0.6,0.9").values == (0.6, 0.9)
    for bad in ("mass=1:2:1", "step_height", "speed=1:0:0.1", "speed=a:b:c", "friction=0.5:1"):
        with pytest.raises(SweepError):
            Sweep.parse(bad)


def test_sweep_cli_table_and_plot(capsys, tmp_path):
    code = main(
        [
            "sweep",
            "step_height=0.1:0.2:0.1",
            "--controller",
            "passive",
            "--seeds",
            "2",
            "--jobs",
            "2",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "| step_height | passive |" in out and "(2/2)" in out
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_sweep_out_of_range_value_is_refused_before_running(capsys, tmp_path):
    code = main(["sweep", "step_height=0.3:0.6:0.1", "--out", str(tmp_path / "x")])
    assert code == 2
    assert "step height=0.5 is out of range: allowed 0 to 0.45 m" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_run_with_jobs_gives_the_serial_numbers(capsys, tmp_path):
    args = ["run", "--controller", "passive", "--episodes", "3", "--step-height", "0.1", "--format", "json"]
    assert main([*args, "--no-progress", "--no-floor"]) == 0
    serial = json.loads(capsys.readouterr().out)
    assert main([*args, "--no-progress", "--no-floor", "--jobs", "2", "--out", str(tmp_path / "o")]) == 0
    parallel = json.loads(capsys.readouterr().out)
    strip = lambda doc: [  # noqa: E731
        {k: v for k, v in e["metrics"].items() if not k.startswith("ctrl_time")}
        for e in doc["controllers"]["passive"]["episodes"]
    ]
    assert strip(serial) == strip(parallel)
    assert len(list((tmp_path / "o" / "traces").iterdir())) == 3  # the traces came back from the workers
