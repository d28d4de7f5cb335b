"""What a newcomer trips over first: flags that were ignored, hangs, bare library errors, ``--help`` nits."""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from suspension.evaluation.cli import SUBCOMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in extra or extra[k] is not None}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return {**env, **{k: v for k, v in extra.items() if v is not None}}


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--no-monitor"], "--no-monitor applies"),
        (["--protocol", "field"], "--protocol applies"),
        (["--protocol", "paper", "--no-monitor"], "--no-monitor and --protocol apply"),
    ],
)
def test_suite_refuses_the_faults_suites_flags_without_faults(capsys, flags, named):
    assert main(["suite", *flags, "--controller", "passive", "--seeds", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert named in err and "add --faults" in err and "Traceback" not in err


def test_an_unreachable_ray_address_fails_at_once(capsys):
    t0 = time.monotonic()
    code = main(
        [
            "sweep",
            "step_height=0.1",
            "--controller",
            "passive",
            "--seeds",
            "1",
            "--backend",
            "ray",
            "--ray-address",
            "127.0.0.1:1",
            "--no-progress",
        ]
    )
    assert code == 2 and time.monotonic() - t0 < 15
    assert "--ray-address 127.0.0.1:1: no Ray cluster answers there" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--backend", "ray", "--ray-address", "nonsense"], "expected HOST:PORT"),
        (["--backend", "ray", "--ray-address", "127.0.0.1:99999"], "a port 1 to 65535"),
        (["--ray-address", "127.0.0.1:6379"], "--ray-address needs --backend ray"),
    ],
)
def test_a_bad_ray_address_is_refused(capsys, flags, message):
    assert main(["sweep", "step_height=0.1", "--controller", "passive", *flags]) == 2
    assert message in capsys.readouterr().err


def test_view_without_a_display_says_how_to_get_one(tmp_path):
    # A subprocess: before the fix, GLFW's failure ended the whole process.
    proc = subprocess.run(
        [sys.executable, "-m", "suspension.evaluation.cli", "view", "--controller", "passive", "--max-seconds", "1"],
        env=_env(DISPLAY=None, WAYLAND_DISPLAY=None),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    assert "no display" in proc.stderr and "xvfb-run" in proc.stderr and "GLFW" not in proc.stderr


def _helps() -> dict[str, str]:
    """Every parser's --help text, by its command line."""
    out = {}

    def walk(parser, prefix):
        out[" ".join(prefix) or PROG] = parser.format_help()
        for action in parser._actions:
            if action.__class__.__name__ == "_SubParsersAction":
                for name, sub in action.choices.items():
                    walk(sub, [*prefix, name])

    walk(build_parser(), [])
    return out


PROG = "suspension-eval"


def test_help_has_no_doubled_defaults_literal_percents_or_markup():
    helps = _helps()
    assert {"run", "sweep", "suite", "floor", "baseline update"} <= set(helps)
    for cmd, text in helps.items():
        flat = " ".join(text.split())
        assert "(default: None)" not in flat, cmd
        assert "%%" not in flat, cmd
        assert "`" not in flat, cmd
        # One default per flag: a "(default: ...)" is never followed by another before the next flag.
        assert not re.search(r"\(default:[^)]*\)[^-]*\(default:", flat), cmd


def test_floor_examples_one_per_line():
    text = _helps()["floor"]
    examples = text.split("examples:\n", 1)[1].splitlines()
    assert len(examples) == 4 and all(line.startswith("  suspension-eval floor ") for line in examples)


def test_baseline_update_documents_and_checks_its_controller_flag(capsys):
    assert "--controller" in _helps()["baseline update"]
    assert main(["baseline", "update", "--controller", "pid", "--file", "/nonexistent/x.json"]) == 2
    assert "--controller 'pid' needs --no-rounding" in capsys.readouterr().err


def test_a_seed_range_reads_as_whole_numbers(capsys):
    assert main(["run", "--seed", "-1", "--no-floor"]) == 2
    assert "allowed 0 to 2147483647" in capsys.readouterr().err


def test_an_unknown_subcommand_lists_the_subcommands(capsys):
    assert main(["swep", "speed=0.3,0.5"]) == 2
    err = capsys.readouterr().err
    assert "unknown subcommand 'swep'" in err and ", ".join(SUBCOMMANDS) in err
    assert "unrecognized arguments" not in err


def test_version_from_the_package_metadata(capsys):
    from importlib import metadata

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"suspension-eval {metadata.version('suspension')}"
    from suspension.training.cli import main as train_main

    with pytest.raises(SystemExit) as exc:
        train_main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"suspension-train {metadata.version('suspension')}"


def test_train_help_has_no_rst_markup(capsys):
    from suspension.training.cli import _parser

    assert "``" not in _parser().format_help()


def test_mujoco_warnings_leave_no_log_file_in_the_working_directory(tmp_path):
    code = (
        "import math, mujoco, suspension.sim\n"
        'm = mujoco.MjModel.from_xml_string(\'<mujoco><worldbody><body><freejoint/><geom size="0.1"/>'
        "</body></worldbody></mujoco>')\n"
        "d = mujoco.MjData(m)\n"
        "d.qvel[0] = math.inf\n"
        "mujoco.mj_step(m, d)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=_env(), cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "Nan, Inf or huge value" in proc.stdout + proc.stderr  # the warning is still shown
    assert not list(tmp_path.iterdir()), "MuJoCo wrote a file in the working directory"


@pytest.mark.parametrize(("flags", "label"), [(["--sweep", "link_limit=37,45"], "floor")])
def test_floor_shows_progress_on_stderr_unless_told_not_to(capsys, flags, label):
    # --lifted runs through the same bar ("lifted-wheel floor"), at a minute per margin: not repeated here.
    assert main(["floor", "--heights", "0.32", *flags]) == 0
    out, err = capsys.readouterr()
    assert f"{label}: " in err and "2/2" in err and label + ":" not in out
    assert main(["floor", "--heights", "0.32", *flags, "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
