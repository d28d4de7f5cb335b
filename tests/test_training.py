"""Training end to end, the SAC controller adapter, and the shipped policy."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_residual import RESIDUAL, ZeroModel

from suspension.controllers import available, make
from suspension.controllers.sac import PolicyLoadError, SacController, load_model, shipped_policy_path
from suspension.evaluation.harness import evaluate, run_episode
from suspension.settings import SettingsError
from suspension.task.scenario import Scenario
from suspension.training.cli import main as train_main
from suspension.training.config import ALGOS, default_config_path, load_config, override

RESIDUAL_ROUTE = default_config_path("sac").parent / "routes" / "sac_residual.yaml"
"""The residual-on-the-PID route (v0), whose zero action is the PID."""


def _tiny(algo: str, path: Path | None = None):  # type: ignore[no-untyped-def]
    cfg = load_config(algo, path)
    if algo == "ppo":
        algo_cfg = dataclasses.replace(cfg.algo, n_steps=64, batch_size=32, n_epochs=1)
    else:
        algo_cfg = dataclasses.replace(cfg.algo, learning_starts=100, batch_size=32)
    cfg = dataclasses.replace(cfg, algo=algo_cfg)
    return override(
        cfg,
        # The paper's world (the field's run-ups are 2-5 m): a tiny run stays a second long.
        env={"protocol": "paper", "approach": 0.8, "act_distance": 1.0, "max_steps": 60},
        train={
            "timesteps": 300,
            "n_envs": 1,
            "eval_freq": 200,
            "eval_heights": (0.30,),
            "demo_episodes": 0,
            "bc_steps": 0,
            "eval_episodes": 1,
            "eval_at_start": False,
        },
    )


def test_demonstrations_fill_the_buffer_and_cloning_fits_them() -> None:
    import torch

    from suspension.controllers.residual import ActionSettings
    from suspension.training.demos import behaviour_clone, collect
    from suspension.training.train import build_model, make_vec_env

    cfg = override(_tiny("sac"), env={"action": ActionSettings()})
    cfg = override(cfg, train={"demo_controller": "pid", "demo_episodes": 2, "n_envs": 2})
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        stats = collect(model, cfg)
        assert stats["episodes"] == 2 and stats["transitions"] > 20
        assert model.replay_buffer.size() * 2 == stats["transitions"]
        acts = model.replay_buffer.actions[: model.replay_buffer.size()]
        assert np.all(np.abs(acts) <= 1.0) and np.abs(acts).max() > 0.1  # the pid moved its links
        obs = torch.as_tensor(
            model.replay_buffer.observations[: model.replay_buffer.size()].reshape(-1, model.observation_space.shape[0])
        )
        target = torch.as_tensor(acts.reshape(-1, 4))
        with torch.no_grad():
            before = float(torch.mean((model.actor(obs, deterministic=True) - target) ** 2))
        after = behaviour_clone(model, 200, 64)
        assert after < 0.5 * before
    finally:
        env.close()


def test_demo_settings_need_a_controller() -> None:
    cfg = load_config("sac")
    with pytest.raises(SettingsError, match="demo_controller"):
        override(cfg, train={"demo_controller": "", "demo_episodes": 3})


@pytest.mark.parametrize("algo", ALGOS)
def test_tiny_training_run_saves_loadable_model(algo: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from suspension.training.train import train

    # SAC with its actor frozen past the run's end: the one evaluation is the untrained actor's.
    run = override(_tiny(algo), train={"actor_freeze_steps": 10_000}) if algo == "sac" else _tiny(algo)
    result = train(algo, run, tmp_path, argv=["test"])
    err = capsys.readouterr().err
    # 300 requested: whole rollouts of 64 steps on one env (the v0 configs' train_freq, PPO's tiny n_steps)
    # make 320; the v1 configs update every step.
    steps = 300 if getattr(run.algo, "train_freq", 64) == 1 else 320
    assert result.requested == 300 and result.steps == steps
    assert f"{steps}/{steps}" in err and f"{steps + 1}/" not in err and "step [" not in err  # ends at its total
    assert result.final_model.is_file()
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["config"]["algo_name"] == algo and cfg["config"]["train"]["timesteps"] == 300
    assert (tmp_path / "learning_curves.png").stat().st_size > 1000
    # One loss row (at the end) draws no curve: the SAC figure is not written, and the run says so.
    assert not (tmp_path / "sac_training.png").exists()
    assert (algo != "sac") or "not written: sac_training.png" in err
    assert len((tmp_path / "evaluations.csv").read_text().splitlines()) == 2
    assert result.evaluations == 1 and not result.final_evaluated
    assert len((tmp_path / "curves.csv").read_text().splitlines()) >= 3
    if algo == "sac":  # the actor is frozen for 10000 steps: the one evaluation is not kept
        assert result.best_model is None and not (tmp_path / "best_model.zip").exists()
        assert "ran while the actor was frozen" in result.no_best_reason
    else:
        assert result.best_model == tmp_path / "best_model.zip" and result.best_model.is_file()
        assert result.best_timesteps == 200 and result.no_best_reason == ""
    assert "-inf" not in err + result.summary()
    model = load_model(tmp_path / "final_model.zip")
    ctrl = SacController(str(tmp_path / "final_model.zip"))
    assert ctrl.act_distance == 1.0  # read from the run's config.json
    action, _ = model.predict(np.zeros(model.observation_space.shape, dtype=np.float32), deterministic=True)
    # The packaged configurations' symmetric residual: two actions (rear, front).
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)
    assert ctrl.head.settings == run.env.action


def _tiny_yaml(tmp_path: Path, algo: str = "sac", **train: object) -> Path:
    """The tiny run's configuration as a YAML file for the command line (SAC: the residual route's, whose
    rollouts of 64 steps round 300 requested steps up to 320)."""
    import yaml

    from suspension.training.config import config_dict

    base = _tiny(algo, RESIDUAL_ROUTE if algo == "sac" else None)
    cfg = override(base, train=dict(train)) if train else base
    data = config_dict(algo, cfg)
    del data["algo_name"]
    path = tmp_path / f"{algo}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_cli_says_honestly_that_no_best_model_exists(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    conf = _tiny_yaml(tmp_path, eval_freq=1000)
    out = tmp_path / "run"
    assert train_main(["--config", str(conf), "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert (
        "no periodic evaluation ran (320 steps < eval_freq 1000): no best_model.zip; "
        "final_model.zip is the last policy, not evaluated"
    ) in cap.out
    assert "training: sac, 320 steps (300 requested, rounded up to whole rollouts of 64 steps x 1 env(s))" in cap.err
    assert not (out / "best_model.zip").exists() and (out / "final_model.zip").is_file()
    assert "-inf" not in cap.out + cap.err and "{'" not in cap.out + cap.err  # no raw dict
    assert (out / "evaluations.csv").read_text().splitlines()[1:] == []


def test_a_stale_best_model_of_an_earlier_run_is_removed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "best_model.zip").write_text("an earlier run's")
    assert train_main(["--config", str(_tiny_yaml(tmp_path, eval_freq=1000)), "--out", str(out)]) == 0
    assert not (out / "best_model.zip").exists()
    assert "best model: none" in capsys.readouterr().out


def test_planned_timesteps_is_what_sb3_runs() -> None:
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import DummyVecEnv

    from suspension.training.callbacks import planned_timesteps

    env = DummyVecEnv([lambda: gym.make("Pendulum-v1")] * 2)
    ppo = sb3.PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, device="cpu", seed=0)
    assert planned_timesteps(ppo, 300) == 512  # ceil(300 / (128 * 2)) * 256
    ppo.learn(300)
    assert ppo.num_timesteps == 512
    assert planned_timesteps(ppo, 512) == 512
    sac = sb3.SAC("MlpPolicy", env, train_freq=64, learning_starts=10_000, device="cpu", seed=0)
    assert planned_timesteps(sac, 300) == 384  # ceil(300 / (64 * 2)) * 128
    sac.learn(300)
    assert sac.num_timesteps == 384


def test_every_timesteps_stays_on_its_grid() -> None:
    from stable_baselines3.common.callbacks import BaseCallback

    from suspension.training.callbacks import EveryTimesteps

    class Count(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.at: list[int] = []

        def _on_step(self) -> bool:
            self.at.append(self.num_timesteps)
            return True

    class FakeModel:
        num_timesteps = 0

    child = Count()
    every = EveryTimesteps(1001, child)
    model = FakeModel()
    every.init_callback(model)  # type: ignore[arg-type]
    for n in range(2, 4004, 2):  # two envs: the counter moves by 2
        model.num_timesteps = n
        every.on_step()
    assert child.at == [1002, 2002, 3004]  # the first step at or past 1001, 2002, 3003


def test_progress_bar_shows_best_only_once_a_model_is_kept() -> None:
    import io
    from types import SimpleNamespace

    from suspension.training.callbacks import ProgressBar

    curves = SimpleNamespace(crossing_rate=lambda: 0.25)
    evaluation = SimpleNamespace(best_score=None)
    model = SimpleNamespace(num_timesteps=0)
    text = io.StringIO()
    bar = ProgressBar(1000, "sac training", curves, evaluation, postfix_every=500, file=text)  # type: ignore[arg-type]
    bar.init_callback(model)  # type: ignore[arg-type]
    bar.on_training_start({}, {})
    model.num_timesteps = 500
    bar.on_step()
    assert "cross=0.25" in text.getvalue() and "best" not in text.getvalue()
    evaluation.best_score = 477.5
    model.num_timesteps = 1000
    bar.on_step()
    bar.on_training_end()
    assert "best=477.5" in text.getvalue() and "1000/1000" in text.getvalue() and "inf" not in text.getvalue()


def test_training_pace_leaves_the_evaluations_out() -> None:
    from suspension.training.callbacks import TrainingPace

    pace = TrainingPace()
    pace.start(0.0)
    pace.step(1, 0.01)
    pace.evaluated(60.0)  # the first evaluation, at the first step: a minute with no step taken
    pace.step(2, 60.02)
    assert pace.rate is None and pace.remaining(1000) is None  # 0.02 s of training: no estimate yet
    pace.step(200, 62.02)
    assert pace.train_s == pytest.approx(2.02) and pace.rate == pytest.approx(200 / 2.02)
    # 800 steps at 99 step/s, and two evaluations left at the first one's 60 s.
    assert pace.remaining(1000) == pytest.approx(800 * 2.02 / 200)
    assert pace.remaining(1000, 2) == pytest.approx(800 * 2.02 / 200 + 120.0)


def test_progress_bar_labels_the_evaluation_and_estimates_from_training_steps() -> None:
    import io
    from types import SimpleNamespace

    from suspension.training.callbacks import ProgressBar

    now = [0.0]
    evaluation = SimpleNamespace(best_score=None)
    model = SimpleNamespace(num_timesteps=0)
    text = io.StringIO()
    schedule = SimpleNamespace(next_trigger=5000, n_steps=5000)  # the next evaluation past the run's end
    bar = ProgressBar(
        1000,
        "sac training",
        None,
        evaluation,  # type: ignore[arg-type]
        file=text,
        schedule=schedule,  # type: ignore[arg-type]
        clock=lambda: now[0],
    )
    bar.init_callback(model)  # type: ignore[arg-type]
    bar.on_training_start({}, {})

    def step(n: int, t: float) -> str:
        now[0], model.num_timesteps = t, n
        bar.on_step()
        bar.bar.refresh()
        return text.getvalue().split("\r")[-1]

    step(1, 0.01)
    bar.evaluation_started("evaluating 20 validation worlds")
    assert "sac training [evaluating 20 validation worlds]" in text.getvalue().split("\r")[-1]
    bar.evaluation_ended(60.0)
    line = step(2, 60.02)
    assert "[evaluating" not in line and "<?, ?step/s" in line, line  # no estimate from the evaluation's minute
    line = step(200, 62.02)
    assert "<00:08, 99.01step/s" in line, line  # 800 steps at 99 step/s: tqdm's 200 in 62 s said 4:08
    bar.on_training_end()


def test_sac_figure_is_written_only_with_data(tmp_path: Path) -> None:
    from suspension.training.plots import plot_sac

    head = "timesteps,actor_loss,critic_loss,ent_coef,policy_loss,value_loss\n"
    (tmp_path / "losses.csv").write_text(head + "500,-0.1,50,0.02,,\n")
    assert plot_sac(tmp_path) is None and not (tmp_path / "sac_training.png").exists()
    (tmp_path / "losses.csv").write_text(head + "500,-0.1,50,0.02,,\n1000,-0.2,40,0.019,,\n")
    assert plot_sac(tmp_path) == tmp_path / "sac_training.png"
    assert (tmp_path / "sac_training.png").stat().st_size > 1000


def _fake_run(path: Path, algo: str, rewards: list[float]) -> Path:
    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps({"command": None, "config": {"algo_name": algo}}))
    rows = "".join(f"{100 * (k + 1)},0.1,{r},100,crossed,10,0.3\n" for k, r in enumerate(rewards))
    (path / "curves.csv").write_text("timesteps,wall_s,reward,length,outcome,peak_pitch_deg,height\n" + rows)
    return path


def test_compare_labels_runs_apart_and_refuses_non_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from suspension.training.plots import run_label

    a = _fake_run(tmp_path / "sac", "sac", [1.0, 2.0, 3.0])
    b = _fake_run(tmp_path / "sac_scratch", "sac", [0.0, 0.5, 1.0])
    assert [run_label(a), run_label(b)] == ["SAC (sac)", "SAC (sac_scratch)"]
    from matplotlib.figure import Figure

    legends: list[list[str]] = []
    savefig = Figure.savefig

    def spy(fig: Figure, *args: Any, **kwargs: Any) -> None:
        legend = fig.axes[0].get_legend()
        legends.append([t.get_text() for t in legend.get_texts()] if legend else [])
        savefig(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    figs = tmp_path / "figs"
    assert train_main(["--compare", str(a), str(b), "--out", str(figs)]) == 0
    assert (figs / "learning_curves.png").stat().st_size > 1000
    assert legends == [["SAC (sac)", "SAC (sac_scratch)"]]  # the figure's own legend tells them apart
    not_a_run = tmp_path / "notes"
    not_a_run.mkdir()
    (not_a_run / "curves.csv").write_text("x\n")
    for bad in (not_a_run, tmp_path / "missing", a / "curves.csv"):
        out = tmp_path / "figs2"
        assert train_main(["--compare", str(a), str(bad), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert str(bad) in err and "Traceback" not in err and not out.exists()


def _snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit status and stderr of ``suspension-train argv`` (argparse's own errors exit through SystemExit)."""
    try:
        code = train_main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


_BROKEN = {
    "missing": None,
    "broken YAML": "algo: [1\n",
    "unknown key": "algo:\n  learnin_rate: 0.1\n",
    "out of range": "train:\n  timesteps: -3\n",
    "wrong type": "algo:\n  net_arch: 5\n",
    "section not a mapping": "algo: 5\n",
    "not a mapping": "- 1\n- 2\n",
}


@pytest.mark.parametrize("case", sorted(_BROKEN))
def test_cli_refuses_a_bad_config_file(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    conf = tmp_path / "conf.yaml"
    text = _BROKEN[case]
    if text is not None:
        conf.write_text(text)
    before = _snapshot(tmp_path)
    code, err = _run_cli(["--config", str(conf), "--out", str(tmp_path / "run")], capsys)
    assert code == 2 and str(conf) in err and "Traceback" not in err, err
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("case", ["procfs", "under a file", "a file", "empty", "blank"])
def test_cli_refuses_an_unwritable_out(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # "runs" below is the default output's root, relative to here
    afile = tmp_path / "afile"
    afile.write_text("")
    outs = {"procfs": "/proc/x", "under a file": str(afile / "x"), "a file": str(afile), "empty": "", "blank": "  "}
    out = outs[case]
    before = _snapshot(tmp_path)
    code, err = _run_cli(["--out", out, "--timesteps", "100"], capsys)
    assert code == 2 and "--out" in err and (out.strip() == "" or out in err) and "Traceback" not in err, err
    assert _snapshot(tmp_path) == before and not Path("/proc/x").exists() and not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("flag", "value", "named"),
    [
        ("--timesteps", "0", "timesteps=0"),
        ("--timesteps", "-5", "timesteps=-5"),
        ("--timesteps", "many", "'many'"),
        ("--n-envs", "0", "n_envs=0"),
        ("--n-envs", "65", "n_envs=65"),
        ("--n-envs", "2.5", "'2.5'"),
        ("--algo", "a2c", "'a2c'"),
        ("--seed", "-1", "seed=-1"),
        ("--eval-freq", "0", "eval freq=0"),
    ],
)
def test_cli_refuses_bad_flag_values_naming_them(
    flag: str, value: str, named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code, err = _run_cli([flag, value, "--out", str(out)], capsys)
    assert code == 2 and named in err and "Traceback" not in err, err
    assert not out.exists()


def test_cli_errors_on_the_real_stderr_have_no_traceback(tmp_path: Path) -> None:
    import subprocess

    broken = tmp_path / "broken.yaml"
    broken.write_text("train: {timesteps: [\n")
    for argv in (["--config", str(broken)], ["--out", "/proc/x"]):
        cmd = [sys.executable, "-m", "suspension.training.cli", *argv, "--timesteps", "100"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stderr.startswith("error: ") and "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.yaml"]


def test_an_interrupt_removes_the_run_directory_it_created(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from suspension.training import callbacks

    def interrupt(self: object) -> bool:
        raise KeyboardInterrupt

    monkeypatch.setattr(callbacks.ProgressBar, "_on_step", interrupt)
    conf = _tiny_yaml(tmp_path)
    out = tmp_path / "runs" / "sac"
    assert train_main(["--config", str(conf), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert f"interrupted: removed {tmp_path / 'runs'}" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()
    out.mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    assert train_main(["--config", str(conf), "--out", str(out)]) == 130
    assert "existed before this run" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"


_INT_FLAGS = {
    "--timesteps": (1, 1_000_000_000),
    "--n-envs": (1, 64),
    "--seed": (0, 2**31 - 1),
    "--eval-freq": (1, 1_000_000_000),
}


def _bad_values() -> Any:
    """Hypothesis strategy of (flag, bad value) pairs, every flag of ``suspension-train``."""
    from hypothesis import strategies as st

    def outside(lo: int, hi: int) -> Any:
        return st.one_of(st.integers(max_value=lo - 1), st.integers(min_value=hi + 1)).map(str)

    not_an_int = st.text(min_size=1, max_size=8).filter(lambda s: not s.strip().lstrip("+-").isdigit())
    ints = [st.tuples(st.just(f), st.one_of(outside(lo, hi), not_an_int)) for f, (lo, hi) in _INT_FLAGS.items()]
    algo = st.tuples(st.just("--algo"), st.text(max_size=8).filter(lambda s: s not in ALGOS))
    reward = st.tuples(st.just("--reward"), st.text(max_size=8).filter(lambda s: s not in ("paper", "shaped")))
    name = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)
    out = st.tuples(st.just("--out"), st.one_of(name.map(lambda n: f"/proc/{n}/run"), st.sampled_from(["", " "])))
    config = st.tuples(st.just("--config"), name.map(lambda n: f"/nonexistent/{n}.yaml"))
    return st.one_of(*ints, algo, reward, out, config)


def test_property_bad_flag_values_exit_2_without_traceback_or_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from hypothesis import HealthCheck, given, settings

    monkeypatch.chdir(tmp_path)  # the default --out, runs/<algo>, would land here
    out = tmp_path / "run"

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(_bad_values())
    def check(case: tuple[str, str]) -> None:
        flag, value = case
        argv = [flag, value] if flag == "--out" else [flag, value, "--out", str(out)]
        code, err = _run_cli(argv, capsys)
        assert code == 2, (argv, err)
        assert "Traceback" not in err and err.strip(), (argv, err)
        assert list(tmp_path.iterdir()) == [], argv

    check()


def test_configs_load_and_refuse_unknown_keys(tmp_path: Path) -> None:
    for algo in ALGOS:
        cfg = load_config(algo)
        assert cfg.train.timesteps > 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo:\n  learnin_rate: 0.1\n")
    with pytest.raises(SettingsError, match="learnin_rate"):
        load_config("sac", bad)


def test_sac_registered_without_importing_torch_for_pid() -> None:
    assert "sac" in available()
    import subprocess

    code = "import sys, suspension.controllers as c; c.make('passive'); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_and_corrupt_policy_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.zip"
    with pytest.raises(PolicyLoadError, match=r"nope\.zip"):
        make("sac", policy=str(missing))
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip at all")
    with pytest.raises(PolicyLoadError, match=r"corrupt\.zip"):
        make("sac", policy=str(corrupt))


def test_shipped_policy_metadata_records_command_seed_config() -> None:
    path = shipped_policy_path()
    assert path.is_file(), f"shipped policy {path} missing"
    assert path.stat().st_size < 5_000_000
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"].startswith("suspension-train --algo sac")
    assert isinstance(meta["seed"], int)
    assert meta["config"]["algo_name"] == "sac"


def test_shipped_policy_record_is_its_runs_own() -> None:
    # The run wrote it: the split it trained, validated and tested on, the kept file, the test worlds.
    meta = json.loads(shipped_policy_path().with_suffix(".json").read_text())
    assert meta["command"].startswith("suspension-train --algo sac --seeds 0-") and "--ship" in meta["command"]
    assert meta["seeds"] == "train seeds 1000-9999; validation seeds 10000-19999; test seeds 0-999"
    assert meta["config"]["env"]["protocol"] == "field" and meta["config"]["train"]["eval_seed"] == 10_000
    assert all(r["seed"] in range(10_000, 20_000) for r in meta["evaluation"])
    assert [r["seed"] for r in meta["test"]["rows"]] == list(range(20))


def test_shipped_policy_is_learned_from_scratch() -> None:
    # A trained checkpoint (not the start) of the packaged configuration: the v1 task, absolute link targets, no
    # classical controller inside the policy, no demonstrations.
    meta = json.loads(shipped_policy_path().with_suffix(".json").read_text())
    assert meta["timesteps"] > 1 and meta["kept"] == "best_model.zip"
    env, train = meta["config"]["env"], meta["config"]["train"]
    assert env["reward"] == "v1" and env["observation"] == "scaled" and env["action"]["form"] == "absolute"
    assert train["demo_episodes"] == 0 and train["bc_steps"] == 0 and not train["zero_init_actor"]
    shipped = load_config("sac")
    assert env["curriculum"] == dataclasses.asdict(shipped.env.curriculum) and env["v1"]["peak"] == shipped.env.v1.peak


def test_shipped_policy_crosses_its_test_worlds_below_the_springs() -> None:
    # Its own record (the command's test on field test worlds 0-19), re-measured on one world: the figure is the
    # harness's, not a copy. A policy that stalls, or climbs no better than no control at all, fails here.
    from suspension.task import protocol
    from suspension.training.seeds import TestWorlds, score_controller

    meta = json.loads(shipped_policy_path().with_suffix(".json").read_text())
    rows = meta["test"]["rows"]
    crossed = [r["peak_pitch_deg"] for r in rows if r["crossed"]]
    assert len(crossed) >= 19, [r["outcome"] for r in rows]
    again = score_controller(make("sac"), TestWorlds(episodes=1))[0]
    # Torch's CPU kernels may round differently on another CPU: the same episode to a hundredth of a degree.
    assert again["crossed"] == rows[0]["crossed"]
    assert again["peak_pitch_deg"] == pytest.approx(rows[0]["peak_pitch_deg"], abs=0.05)
    passive = [
        run_episode(make("passive"), protocol.load("field").world(Scenario(step_height=0.32), s), s).metrics
        for s in range(3)
    ]
    mine = [r for r in rows[:3] if r["crossed"]]
    assert np.mean([r["peak_pitch_deg"] for r in mine]) < np.mean([m["peak_pitch_deg"] for m in passive])


def test_shipped_policy_is_not_the_pid() -> None:
    sac = evaluate("sac", Scenario(step_height=0.32), episodes=1).episodes[0]
    pid = evaluate("pid", Scenario(step_height=0.32), episodes=1).episodes[0]
    assert abs(sac.metrics["peak_pitch_deg"] - pid.metrics["peak_pitch_deg"]) > 0.01
    n = min(len(sac.trace["cmd_rl"]), len(pid.trace["cmd_rl"]))
    assert not np.allclose(sac.trace["cmd_rl"][:n], pid.trace["cmd_rl"][:n], equal_nan=True)


def test_unknown_demo_controller_is_refused() -> None:
    cfg = load_config("sac")
    with pytest.raises(SettingsError, match=r"demo_controller='nope'.*pid"):
        override(cfg, train={"demo_controller": "nope"})


def test_actor_learning_rate_holds_through_updates_and_the_model_reloads(tmp_path: Path) -> None:
    from suspension.training.train import build_model, make_vec_env

    cfg = _tiny("sac")
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, actor_learning_rate=3e-5))
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        model.learn(total_timesteps=200)
        assert model.actor.optimizer.param_groups[0]["lr"] == 3e-5
        assert model.critic.optimizer.param_groups[0]["lr"] == cfg.algo.learning_rate
        model.save(tmp_path / "m.zip")
    finally:
        env.close()
    assert type(load_model(tmp_path / "m.zip")).__name__ == "SAC"


def test_a_linear_learning_rate_falls_to_nothing_by_the_runs_end_and_the_model_reloads(tmp_path: Path) -> None:
    from suspension.training.train import build_model, make_vec_env

    cfg = _tiny("sac")
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, lr_schedule="linear"))
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        model.learn(total_timesteps=200)
        # SB3 sets the rate before each update from the progress left: at the last update, (next to) nothing.
        assert 0.0 <= model.critic.optimizer.param_groups[0]["lr"] <= cfg.algo.learning_rate * 0.01
        assert model.lr_schedule(1.0) == cfg.algo.learning_rate and model.lr_schedule(0.5) == cfg.algo.learning_rate / 2
        model.save(tmp_path / "m.zip")
    finally:
        env.close()
    assert load_model(tmp_path / "m.zip").lr_schedule(0.25) == cfg.algo.learning_rate / 4


def test_an_unknown_learning_rate_schedule_is_refused() -> None:
    from suspension.training.config import SacHyper

    with pytest.raises(SettingsError, match=r"lr_schedule.*constant.*linear"):
        SacHyper(lr_schedule="cosine")


def test_actor_learning_rate_out_of_range_is_refused() -> None:
    from suspension.training.config import SacHyper

    with pytest.raises(SettingsError, match="actor learning rate"):
        SacHyper(actor_learning_rate=5.0)


def test_periodic_evaluation_runs_every_validation_world_of_every_height() -> None:
    from suspension.controllers.residual import ActionSettings
    from suspension.training.train import eval_score, evaluate_model

    cfg = override(load_config("sac", RESIDUAL_ROUTE), env={"action": ActionSettings(**RESIDUAL), "protocol": "field"})
    model = ZeroModel(16, 2)
    rows = evaluate_model(model, cfg, (0.26, 0.30), 10_000, episodes=2)
    assert [(r["height"], r["seed"]) for r in rows] == [(0.26, 10_000), (0.26, 10_001), (0.30, 10_000), (0.30, 10_001)]
    single = evaluate_model(model, cfg, (0.30,), 10_001)
    assert single[0]["peak_pitch_deg"] == rows[3]["peak_pitch_deg"]  # the same episode either way
    crossed = [r["peak_pitch_deg"] for r in rows if r["crossed"]]
    assert crossed and eval_score(rows) == pytest.approx(100.0 * len(crossed) - float(np.mean(crossed)))
    # The worlds are the field's: the same seed at the same height as the PID alone (zero residual).
    from suspension.evaluation.harness import run_episode
    from suspension.task import protocol

    world = protocol.load("field").world(Scenario(step_height=0.30), 10_001)
    assert run_episode(make("pid"), world, 10_001).metrics["peak_pitch_deg"] == rows[3]["peak_pitch_deg"]


def test_periodic_evaluation_refuses_seeds_outside_validation() -> None:
    with pytest.raises(SettingsError, match="validation"):
        override(load_config("sac"), train={"eval_seed": 1000})
    with pytest.raises(SettingsError, match="eval seed 20000"):
        override(load_config("sac"), train={"eval_seed": 19_999, "eval_episodes": 2})


def test_eval_at_start_scores_the_untrained_residual_as_the_pid(tmp_path: Path) -> None:
    from suspension.evaluation.harness import run_episode
    from suspension.task import protocol
    from suspension.training.train import train

    route = _tiny("sac", RESIDUAL_ROUTE)
    cfg = override(route, train={"eval_at_start": True, "zero_init_actor": True, "eval_freq": 1000})
    result = train("sac", cfg, tmp_path, argv=["test"], progress=False)
    rows = (tmp_path / "evaluations.csv").read_text().splitlines()[1:]
    assert len(rows) == 1 and rows[0].startswith("1,")  # the first step, before any update
    assert result.best_model is not None and result.best_timesteps == 1
    # The zero-initialised residual's evaluation is the PID's episode on the same validation world.
    kept = json.loads((tmp_path / "best_model.json").read_text())["evaluation"][0]
    world = protocol.load("paper").world(Scenario(step_height=0.30), 10_000)
    pid = run_episode(make("pid"), world, 10_000).metrics
    assert kept["peak_pitch_deg"] == pid["peak_pitch_deg"]


@pytest.mark.slow
def test_ray_backend_gives_the_local_pools_results(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from suspension.training.seeds import TestWorlds, run_seeds

    cfg = _tiny("sac")
    worlds = TestWorlds(protocol="paper", height=0.2, episodes=1)
    local = run_seeds("sac", cfg, tmp_path / "local", [3], jobs=1, worlds=worlds)
    ray_run = run_seeds("sac", cfg, tmp_path / "ray", [3], jobs=1, worlds=worlds, backend="ray")
    a = json.loads((tmp_path / "local" / "seed_3" / "test.json").read_text())["rows"]
    b = json.loads((tmp_path / "ray" / "seed_3" / "test.json").read_text())["rows"]
    assert a == b and len(a) == 1
    for key in ("references", "worlds"):
        assert local[key] == ray_run[key]
    assert (tmp_path / "ray" / "seed_3" / "final_model.zip").is_file()
