"""suspension-eval: subcommands, formats, outputs, failures shown as failures, bad input, the baseline check."""

import dataclasses
import json
import math
import platform
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from suspension.evaluation import baseline as bl
from suspension.evaluation import harness
from suspension.evaluation.cli import main
from suspension.evaluation.harness import evaluate
from suspension.evaluation.metrics import METRICS, TRACE_COLUMNS, csv_header
from suspension.evaluation.report import format_table
from suspension.task.scenario import Scenario

QUICK = ["--controller", "passive", "--episodes", "1", "--step-height", "0.2", "--no-progress"]


def run(capsys, *args):
    code = main([*QUICK, *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_schema_is_stable(capsys):
    code, out, _ = run(capsys, "--format", "json")
    assert code == 0
    doc = json.loads(out)
    keys = {"schema_version", "protocol", "scenario", "floor_deg", "metrics", "summary_over", "statistics"}
    keys |= {"controllers"}
    assert set(doc) == keys
    assert doc["statistics"]["controllers"]["passive"]["success"]["n"] == 1
    assert doc["schema_version"] == 2
    assert doc["scenario"]["step_height"] == 0.2 and doc["scenario"]["terrain"] == "step"
    assert {"timestep", "friction", "contact_timeconst", "servo_kp", "spring_rate"} <= set(doc["scenario"]["physics"])
    ctrl = doc["controllers"]["passive"]
    assert ctrl["outcomes"] == {"crossed": 1, "stalled": 0, "flipped": 0, "overturned": 0, "timeout": 0}
    assert set(ctrl["summary"]) == set(METRICS) - {"outcome", "failure"}
    assert set(ctrl["summary"]["peak_pitch_deg"]) == {"mean", "min", "max"}
    assert ctrl["episodes"][0]["seed"] == 0
    assert set(ctrl["episodes"][0]["metrics"]) == set(METRICS)
    assert ctrl["episodes"][0]["metrics"]["outcome"] == "crossed"


def test_the_default_subcommand_is_run(capsys):
    assert main([*QUICK]) == 0
    implicit = capsys.readouterr().out
    assert main(["run", *QUICK]) == 0
    explicit = capsys.readouterr().out
    assert implicit.splitlines()[2].split()[:3] == explicit.splitlines()[2].split()[:3] == ["passive", "1/1", "-"]


@pytest.mark.parametrize("fmt", ["table", "markdown", "csv"])
def test_text_formats(capsys, fmt):
    code, out, _ = run(capsys, "--format", fmt)
    assert code == 0
    assert "passive" in out
    if fmt != "csv":
        assert "friction 1" in out and "spring 50 N m/rad" in out  # the plant is printed with the numbers
        assert "figures over the episodes that crossed" in out


def test_default_table_fits_120_columns_and_wide_has_every_column(capsys):
    code, out, _ = run(capsys, "--controller", "passive,pid")
    assert code == 0
    table = out.split("\n\n")[0].splitlines()
    assert max(len(line) for line in table) <= 120
    assert table[0].split()[:3] == ["controller", "crossed", "failures"]  # success first
    code, wide, _ = run(capsys, "--wide")
    assert code == 0 and "est err deg" in wide and "backwards s" in wide and "est err deg" not in out


def test_out_writes_json_traces_with_units_and_plots(capsys, tmp_path):
    out_dir = tmp_path / "res"
    code, _, _ = run(capsys, "--out", str(out_dir))
    assert code == 0
    names = sorted(p.relative_to(out_dir).as_posix() for p in out_dir.rglob("*") if p.is_file())
    assert names == [
        "links.png",
        "phases.md",
        "phases.png",
        "pitch.png",
        "results.json",
        "speed.png",
        "traces/passive_seed0.csv",
    ]
    assert "| passive | middle |" in (out_dir / "phases.md").read_text()
    assert (out_dir / "pitch.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (out_dir / "traces/passive_seed0.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:7] == ["t_s", "x_m", "y_m", "z_m", "speed_mps", "pitch_true_deg", "roll_true_deg"]
    assert header == [csv_header(c) for c in TRACE_COLUMNS]
    # The CSV is in the reports' units: its peak |pitch| is the table's peak pitch in degrees.
    col = header.index("pitch_true_deg")
    pitch = np.array([float(line.split(",")[col]) for line in lines[1:]])
    doc = json.loads((out_dir / "results.json").read_text())
    peak = doc["controllers"]["passive"]["episodes"][0]["metrics"]["peak_pitch_deg"]
    assert np.abs(pitch).max() == pytest.approx(peak, rel=1e-4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "nope"], "unknown nope; choose from passive"),
        (["--step-height", "0.9"], "--step-height 0.9 is out of range: allowed 0 to 0.45 m"),
        (["--speed", "3"], "--speed 3.0 is out of range: allowed 0.05 to 2 m/s"),
        (["--friction", "0"], "--friction 0.0 is out of range"),
        (["--episodes", "0"], "--episodes=0 is out of range: allowed 1 to 1000"),
        (["--format", "xml"], "invalid choice: 'xml'"),
        (["--imu-noise", "perfect"], "invalid choice: 'perfect'"),
        (["--speed", "fast"], "'fast' is not a number"),
        (["--speed", "nan"], "--speed nan is out of range"),
        (["--seeds", "2"], "unrecognized arguments: --seeds"),  # a flag of another subcommand
        (["--video", "x.avi"], "must end in .mp4, .gif, .png"),
        (["--out", ""], "an empty path"),
    ],
)
def test_bad_input_exits_2_without_traceback_and_writes_nothing(capsys, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    out_dir = tmp_path / "never"
    code = main([*QUICK, "--out", str(out_dir), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "speed=0.5,0.7", "--format", "json"],
        ["sweep", "speed=0.5,0.7", "--episodes", "7"],
        ["sweep", "speed=0.5,0.7", "--video", "x.mp4"],
        ["suite", "--step-height", "0.2"],
        ["baseline", "check", "--episodes", "2"],
        ["view", "--jobs", "2"],
    ],
)
def test_a_flag_outside_its_subcommand_is_an_error(capsys, argv):
    assert main(argv) == 2
    assert "unrecognized arguments" in capsys.readouterr().err


@pytest.mark.parametrize("flag", ["--check-baseline", "--update-baseline", "--sweep", "--suite"])
def test_former_mode_flags_name_their_subcommand(capsys, flag):
    assert main([flag]) == 2
    assert "is now a subcommand" in capsys.readouterr().err


@pytest.mark.parametrize("sub", ["run", "sweep", "suite", "baseline", "video", "view"])
def test_help_shows_defaults_and_examples(capsys, sub):
    assert main([sub, "--help"]) == 0
    text = capsys.readouterr().out
    assert "examples:" in text
    if sub not in ("baseline",):
        assert "(default:" in text


def test_unwritable_out_fails_before_simulating(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = main([*QUICK, "--out", str(blocker / "sub")])
    assert code == 2
    assert "is a file, so nothing can be created under it" in capsys.readouterr().err
    code = main([*QUICK, "--out", "/proc/x"])
    assert code == 2 and "not writable" in capsys.readouterr().err


def test_interrupt_leaves_nothing_behind(capsys, tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("suspension.evaluation.commands.common.evaluate", interrupted)
    out_dir = tmp_path / "res" / "deeper"
    assert main([*QUICK, "--out", str(out_dir), "--video", str(tmp_path / "v" / "x.png")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_interrupt_while_writing_removes_the_partial_output(tmp_path, monkeypatch):
    from suspension import outputs

    calls = []
    real = outputs.atomic_write

    def flaky(path, data):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt
        real(path, data)

    monkeypatch.setattr(outputs, "atomic_write", flaky)
    with pytest.raises(KeyboardInterrupt):
        outputs.write_files(tmp_path / "new", {"a.txt": "1", "sub/b.txt": "2", "sub/c.txt": "3"})
    assert list(tmp_path.iterdir()) == []


def test_console_script_exit_code():
    proc = subprocess.run(
        [sys.executable, "-m", "suspension.evaluation.cli", "--controller", "nope"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "unknown nope" in proc.stderr and "Traceback" not in proc.stderr


def test_failed_episodes_are_counted_named_and_not_averaged():
    # The rocker-bogie's middle and rear wheels stall at a 32 cm face.
    scen = Scenario(rover="rocker-bogie")
    res = evaluate("passive", scen, episodes=1)
    ep = res.episodes[0]
    assert not ep.metrics["success"] and ep.metrics["outcome"] == "stalled"
    assert "wheels at the face" in ep.metrics["failure"]
    assert res.outcomes["stalled"] == 1
    assert np.isnan(res.summary["peak_pitch_deg"]["mean"])  # a failure is no figure
    text = format_table([res], scen, None)
    row = text.splitlines()[2].split()
    assert row[:4] == ["passive", "0/1", "1", "stalled"] and row[4] == "-"
    assert f"failed: passive seed 0: {ep.metrics['failure']}" in text


def test_summary_excludes_failures_from_a_crossing_controllers_figures():
    crossed = {**{k: 1.0 for k in METRICS}, "success": True, "peak_pitch_deg": 15.0, "outcome": "crossed"}
    failed = {**crossed, "success": False, "peak_pitch_deg": 0.6, "outcome": "stalled"}
    s = harness.summarise([crossed, failed])
    assert s["peak_pitch_deg"]["mean"] == 15.0  # the stalled run's 0.6 deg is not averaged in
    assert s["success"]["mean"] == 0.5  # but it is counted
    assert harness.count_outcomes([crossed, failed])["stalled"] == 1


def _sb3_zip(path, policy_module):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", json.dumps({"policy_class": {"__module__": policy_module}}))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("text", "is not a stable-baselines3 model zip"),
        ("corrupt", "is not a stable-baselines3 model zip"),
        ("foreign", "unsupported policy class module"),
        ("damaged", "could not be loaded as SAC"),
    ],
)
def test_bad_policy_files_exit_2_naming_the_file(capsys, tmp_path, content, message):
    path = tmp_path / "policy.zip"
    if content == "text":
        path.write_text("not a zip")
    elif content == "corrupt":
        path.write_bytes(b"PK\x03\x04" + b"\x00" * 40)
    elif content == "foreign":
        _sb3_zip(path, "sklearn.linear_model")
    else:
        _sb3_zip(path, "stable_baselines3.sac.policies")
    code = main(["--controller", "sac", "--policy", str(path), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and str(path) in err and "Traceback" not in err


def test_a_policy_of_the_wrong_size_is_refused(capsys, tmp_path):
    import gymnasium as gym
    from stable_baselines3 import SAC

    model = SAC("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=0, device="cpu")
    model.save(tmp_path / "pendulum.zip")
    code = main(["--controller", "sac", "--policy", str(tmp_path / "pendulum.zip"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "observation size 3 fits no observation mode" in err


def test_a_ppo_policy_is_labelled_by_its_algorithm_and_file(capsys, tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO

    import suspension.envs  # noqa: F401 - registers the env

    model = PPO("MlpPolicy", gym.make("suspension/StepTraversal-v0"), n_steps=64, device="cpu")
    path = tmp_path / "ppo.zip"
    model.save(path)
    code = main(
        ["--controller", "sac", "--policy", str(path), "--episodes", "1", "--step-height", "0.1", "--no-progress"]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert out.splitlines()[2].startswith(f"ppo: {path}")


def small_baseline(path, tighten=0.0, successes=None):
    base = Scenario()
    rows = bl.run(["passive"], base, [0.2], 1)
    if tighten or successes is not None:
        r = rows[0]
        rows = [
            bl.Row(
                r.controller,
                r.height,
                r.peak_pitch_deg - tighten,
                r.successes if successes is None else successes,
                r.episodes,
                r.time_to_cross_s,
            )
        ]
    bl.write(path, rows, base, [0.2], 1, 0.5)


def check(path):
    return main(["baseline", "check", "--controller", "passive", "--file", str(path), "--no-progress"])


def test_baseline_check_passes_on_truth_and_fails_when_tightened(capsys, tmp_path):
    path = tmp_path / "b.json"
    small_baseline(path)
    assert check(path) == 0
    assert "All 1 rows pass" in capsys.readouterr().out

    small_baseline(path, tighten=2.0)
    assert check(path) == 1
    out = capsys.readouterr().out
    assert "WORSE" in out and "| passive | 0.20 |" in out

    small_baseline(path, tighten=-2.0)  # the code got better than its table: flagged, so the table tracks it
    assert check(path) == 1
    assert "BETTER: update the baseline" in capsys.readouterr().out

    small_baseline(path, successes=0)
    assert check(path) == 1
    assert "SUCCESS CHANGED" in capsys.readouterr().out


def test_each_rows_tolerance_comes_from_its_seed_spread():
    from suspension.evaluation.harness import ControllerResult, Episode

    def result(peaks):
        eps = [
            Episode(i, {}, {**{k: 1.0 for k in METRICS}, "success": True, "peak_pitch_deg": p, "outcome": "crossed"})
            for i, p in enumerate(peaks)
        ]
        return ControllerResult("x", eps)

    tight = bl.Row.from_result(result([15.0, 15.0, 15.0]), 0.32)
    wide = bl.Row.from_result(result([13.0, 15.0, 17.0, 14.0, 16.0]), 0.32)
    assert tight.tolerance_deg == bl.MIN_TOLERANCE_DEG
    assert wide.tolerance_deg == pytest.approx(2.0 * np.std([13, 15, 17, 14, 16], ddof=1) / np.sqrt(5), abs=1e-4)
    base = [wide]
    assert (
        bl.compare(base, [dataclasses.replace(wide, peak_pitch_deg=15.0 + 0.9 * wide.tolerance_deg)], 0.5)[0].status
        == "ok"
    )
    assert (
        bl.compare(base, [dataclasses.replace(wide, peak_pitch_deg=15.0 + 1.1 * wide.tolerance_deg)], 0.5)[0].status
        == "WORSE"
    )


def test_rounding_spread_widens_the_tolerance_and_the_success_range():
    row = bl.Row("mpc", 0.32, 14.60, 3, 3, 8.0, 0.0, bl.MIN_TOLERANCE_DEG)
    spread = row.with_rounding([dataclasses.replace(row, peak_pitch_deg=14.68, successes=2)])
    assert spread.rounding_spread_deg == pytest.approx(0.08)
    assert spread.tolerance_deg == pytest.approx(bl.ROUNDING_SPREAD_FACTOR * 0.08)
    assert (spread.successes_min, spread.successes_max) == (2, 3)
    verdict = bl.compare([spread], [dataclasses.replace(row, peak_pitch_deg=14.74, successes=2)], 0.5)[0]
    assert verdict.status == "ok"  # within twice the spread, and a count another kernel also gave
    assert bl.compare([spread], [dataclasses.replace(row, successes=1)], 0.5)[0].status == "SUCCESS CHANGED"
    assert bl.compare([row], [dataclasses.replace(row, successes=2)], 0.5)[0].status == "SUCCESS CHANGED"
    # A row whose rerun never crossed has no mean to differ by: its success range carries it.
    lost = row.with_rounding([dataclasses.replace(row, peak_pitch_deg=math.nan, successes=0)])
    assert lost.rounding_spread_deg == 0.0 and lost.successes_min == 0


@pytest.mark.slow
@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="OpenBLAS x86-64 kernels")
def test_baseline_update_records_the_rounding_spread_of_each_row(capsys, tmp_path):
    path = tmp_path / "b.json"
    reruns = bl.rerun_under_kernels("paper", ["passive"])
    assert set(reruns) == set(bl.ALT_KERNELS)
    base = dataclasses.replace(Scenario(), seed=0)
    rows = bl.with_rounding(bl.run(["passive"], base, bl.DEFAULT_HEIGHTS, bl.DEFAULT_EPISODES), reruns)
    for r in rows:
        # The passive springs hardly touch BLAS: their rows agree across kernels to far below a tolerance.
        assert r.rounding_spread_deg is not None and r.rounding_spread_deg < 1e-3
        assert r.successes_min == r.successes_max == r.successes
    bl.write(path, rows, base, bl.DEFAULT_HEIGHTS, bl.DEFAULT_EPISODES, 0.5)
    assert bl.rows_from(bl.load(path)) == rows


def test_baseline_flags_a_controller_without_a_row(capsys, tmp_path):
    path = tmp_path / "b.json"
    bl.write(path, [], Scenario(), [0.2], 1, 0.5)
    assert check(path) == 1
    assert "NO BASELINE" in capsys.readouterr().out


def test_a_terrain_family_table_has_a_row_per_family_and_checks_them(capsys, tmp_path):
    """The terrain protocol's table: one row per (controller, family), each family's worlds its own, checked."""
    from suspension.task.protocol import load as load_protocol

    protocol = load_protocol("terrain").restricted(("flat", "step"))
    heights, episodes, families = bl.protocol_plan(load_protocol("terrain"))
    assert heights == [] and episodes == bl.TERRAIN_EPISODES and len(families) == 9
    rows = bl.run(["passive"], Scenario(), [], 1, families=["flat", "step"], protocol=protocol)
    assert [(r.family, r.successes) for r in rows] == [("flat", 1), ("step", 1)]
    assert rows[0].peak_pitch_deg < 1.0 < 5.0 < rows[1].peak_pitch_deg  # each row ran its own family's world
    path = tmp_path / "t.json"
    bl.write(path, rows, Scenario(), [], 1, 0.5, "terrain", ["flat", "step"])
    doc = bl.load(path)
    assert bl.families_of(doc) == ["flat", "step"] and bl.rows_from(doc) == rows
    worse = [dataclasses.replace(rows[0]), dataclasses.replace(rows[1], peak_pitch_deg=rows[1].peak_pitch_deg - 2)]
    verdicts = bl.compare(worse, rows, 0.5)
    assert [(v.family, v.status) for v in verdicts] == [("flat", "ok"), ("step", "WORSE")]
    assert "| passive | step |" in bl.markdown(verdicts, 0.5)


def test_missing_baseline_file_is_an_error(capsys, tmp_path):
    assert main(["baseline", "check", "--file", str(tmp_path / "none.json")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.slow
def test_committed_baseline_passes(capsys):
    assert main(["baseline", "check", "--no-progress"]) == 0, capsys.readouterr().out


def test_floor_only_for_the_fivebar_on_a_step(capsys):
    code, out, _ = run(capsys, "--format", "json")
    assert code == 0 and json.loads(out)["floor_deg"] > 5.0
    code, out, _ = run(capsys, "--format", "json", "--scenario", "drop")
    assert code == 0 and json.loads(out)["floor_deg"] is None
    code, out, _ = run(capsys, "--format", "json", "--rover", "rocker-bogie")
    assert code == 0 and json.loads(out)["floor_deg"] is None
    code, out, _ = run(capsys, "--scenario", "drop")
    assert "scenario: drop 0.200 m, rover fivebar" in out


def test_field_protocol_draws_paired_worlds_and_records_them(capsys):
    argv = ["run", "--protocol", "field", "--controller", "passive,pid", "--episodes", "2", "--no-floor"]
    assert main([*argv, "--step-height", "0.1", "--format", "json", "--no-progress"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["protocol"]["name"] == "field" and doc["protocol"]["perception"] == "lidar"
    worlds = {name: [e["world"] for e in ctrl["episodes"]] for name, ctrl in doc["controllers"].items()}
    assert worlds["passive"] == worlds["pid"]  # the same seed, the same world: the comparison is paired
    assert worlds["passive"][0] != worlds["passive"][1]  # and another seed, another world
    assert worlds["passive"][0]["perception"] == "lidar"


def test_field_runs_default_to_20_episodes_and_print_their_protocol(capsys, monkeypatch):
    seen = {}

    def fake(controllers, scenario, episodes, *args, **kwargs):
        seen["episodes"] = episodes
        raise KeyboardInterrupt

    monkeypatch.setattr("suspension.evaluation.commands.common.evaluate_all", fake)
    assert main(["run", "--protocol", "field", "--no-progress"]) == 130
    assert seen["episodes"] == 20
    capsys.readouterr()
    assert main(["run", "--protocol", "nope.yaml"]) == 2
    assert "nope.yaml" in capsys.readouterr().err
