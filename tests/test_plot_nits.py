"""Figures a reader can read: coinciding controllers both visible, one palette, axis words, no phantom links."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb

from suspension import palette
from suspension.evaluation import plots
from suspension.evaluation import sweep as sw
from suspension.evaluation.harness import ControllerResult, evaluate
from suspension.task.scenario import Scenario

SCEN = Scenario(approach=0.6, step_height=0.1)


@pytest.fixture(scope="module")
def passive():
    return evaluate("passive", SCEN, episodes=1)


def _line(fig, label_start):
    for ax in fig.axes:
        for ln in ax.get_lines():
            if ln.get_label().startswith(label_start):
                return ln
    raise AssertionError(f"no line labelled {label_start!r}")


@pytest.mark.parametrize("figure", [plots.pitch_figure, plots.speed_figure])
def test_a_controller_identical_to_an_earlier_one_is_dashed_and_says_so(passive, figure):
    twin = ControllerResult("sac", passive.episodes)  # what pid and sac do where the residual adds nothing
    fig = figure([ControllerResult("pid", passive.episodes), twin], SCEN)
    first, second = _line(fig, "pid, 1 seed"), _line(fig, "sac, 1 seed")
    assert first.get_linestyle() == "-" and second.get_linestyle() != "-"
    assert "coincides with pid" in second.get_label() and "coincides" not in first.get_label()
    plt.close(fig)


def test_one_palette_whatever_the_order(passive):
    a = plots.pitch_figure([ControllerResult("sac", passive.episodes), passive], SCEN)
    b = plots.pitch_figure([passive], SCEN)
    assert _line(a, "passive").get_color() == _line(b, "passive").get_color() == palette.CONTROLLER_COLORS["passive"]
    assert _line(a, "sac").get_color() == palette.CONTROLLER_COLORS["sac"]
    assert palette.colors(["pid, seed 0", "sac: runs/x.zip", "sac"]) == [
        palette.CONTROLLER_COLORS["pid"],
        palette.CONTROLLER_COLORS["sac"],
        palette.OTHER_COLORS[0],
    ]
    plt.close(a)
    plt.close(b)


def test_the_sweep_figure_names_its_metric_in_words_and_dashes_a_twin():
    spec = sw.Sweep.parse("step_height=0.1,0.2")
    cells = [sw.Cell(v, c, m, m - 1, m + 1, 3, 3) for v, m in ((0.1, 5.0), (0.2, 9.0)) for c in ("pid", "sac")] + [
        sw.Cell(v, "mpc", 4.0, 3.0, 5.0, 3, 3) for v in (0.1, 0.2)
    ]
    fig = sw.plot_figure(cells, spec, "peak_pitch_deg", "t")
    assert fig.axes[0].get_ylabel() == "peak pitch, deg"
    assert "coincides with pid" in _line(fig, "sac").get_label() and _line(fig, "sac").get_linestyle() != "-"
    assert "coincides" not in _line(fig, "mpc").get_label()
    plt.close(fig)


def test_the_rocker_bogie_links_figure_draws_no_control_links():
    scen = Scenario(rover="rocker-bogie", approach=0.6, step_height=0.1)
    r = evaluate("passive", scen, episodes=1)
    fig = plots.links_figure([r], scen)
    labels = [ln.get_label() for ax in fig.axes for ln in ax.get_lines()]
    assert not any(lab.startswith(("measured", "commanded")) for lab in labels), labels
    assert any("has no control links" in t.get_text() for ax in fig.axes for t in ax.texts)
    plt.close(fig)


def test_the_phases_figure_dots_a_coinciding_trace(passive, monkeypatch):
    from suspension.analysis import floor_plots
    from suspension.sim.scene import front_axle_x

    figs = []
    monkeypatch.setattr(floor_plots, "_png", lambda fig: figs.append(fig) or b"")
    tr = passive.episodes[0].trace
    floor_plots.phases_png({"pid": tr, "sac": tr}, front_axle_x() + SCEN.approach, SCEN.step_height)
    labels = {ln.get_label(): ln for ax in figs[0].axes for ln in ax.get_lines()}
    assert labels["pid"].get_linestyle() == "-"
    twin = labels["sac (coincides with pid: dotted)"]
    assert twin.get_linestyle() != "-"
    plt.close(figs[0])


def _training_run(path, algo, rewards, lengths=None):
    import json

    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps({"command": None, "config": {"algo_name": algo}}))
    lengths = lengths or [100] * len(rewards)
    rows = "".join(
        f"{100 * (k + 1)},0.1,{r},{n},crossed,10,0.3\n" for k, (r, n) in enumerate(zip(rewards, lengths, strict=True))
    )
    (path / "curves.csv").write_text("timesteps,wall_s,reward,length,outcome,peak_pitch_deg,height\n" + rows)
    return path


def _saved_figures(monkeypatch):
    """The figures savefig is called on, kept open (the plotting functions close them after saving)."""
    from matplotlib.figure import Figure

    figs = []
    savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: figs.append(fig) or savefig(fig, *a, **k))
    return figs


def test_identical_training_runs_are_solid_dashed_and_dotted_and_say_so(tmp_path, monkeypatch):
    from suspension.training.plots import plot_compare, plot_seed_curves

    figs = _saved_figures(monkeypatch)
    rewards = [1.0, 3.0, 2.0, 5.0]
    runs = [_training_run(tmp_path / a, a, rewards) for a in ("sac", "td3", "ddpg")]
    runs.append(_training_run(tmp_path / "ppo", "ppo", [0.0, 1.0, 0.5, 2.0], [90, 100, 110, 120]))
    assert plot_compare(runs, tmp_path / "figs") == tmp_path / "figs" / "learning_curves.png"
    ax_r, ax_l = figs[0].axes
    for ax in (ax_r, ax_l):  # the lengths coincide too: sac, td3, ddpg (ppo's differ)
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert list(lines) == [
            "SAC (sac)",
            "TD3 (td3) (coincides with SAC (sac): dashed)",
            "DDPG (ddpg) (coincides with SAC (sac): dotted)",
            "PPO (ppo)",
        ]
        assert len({ln.get_color() for ln in lines.values()}) == 4
        ax.get_legend().remove()
    # Drawn (legends removed: their swatches show every colour anyway), each colour shows along the line.
    canvas = FigureCanvasAgg(figs[0])
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
    lines = ax_r.get_lines()
    shown = [int((np.abs(rgb - np.array(to_rgb(ln.get_color())) * 255).max(axis=-1) < 40).sum()) for ln in lines]
    assert min(shown[:3]) > 0.1 * max(shown[:3]), shown  # all solid, the last drawn hid the others: 0, 0, ...
    # The seed bands of identical groups (evaluations.csv) alike.
    head = "timesteps,wall_s,score,n_crossed,worst_peak_pitch_deg,heights_crossed\n"
    for run in runs:
        (run / "evaluations.csv").write_text(head + "1,1,190,2,10,0.3 0.3\n5000,2,195,2,5,0.3 0.3\n")
    plot_seed_curves({"SAC": runs[:1], "TD3": runs[1:2], "DDPG": runs[2:3]}, tmp_path / "bands.png")
    labels = [ln.get_label() for ln in figs[1].axes[0].get_lines()]
    assert labels == [
        "SAC (1 seeds)",
        "TD3 (1 seeds) (coincides with SAC: dashed)",
        "DDPG (1 seeds) (coincides with SAC: dotted)",
    ]
    plt.close("all")


def test_a_run_too_short_for_a_curve_writes_and_lists_no_empty_figure(tmp_path, capsys):
    from suspension.training.cli import main
    from suspension.training.plots import plot_run, plot_seed_curves

    run = _training_run(tmp_path / "sac_short", "sac", [-155.6])  # one finished episode: a line of one point
    written, skipped = plot_run(run, "ppo")
    assert written == [] and not (run / "learning_curves.png").exists()
    assert skipped == ["learning_curves.png: curves.csv has 1 finished episode(s), a curve needs 2"]
    # Beside a run with a curve it is left out, and the command says so.
    other = _training_run(tmp_path / "td3", "td3", [1.0, 2.0])
    assert main(["--compare", str(run), str(other), "--out", str(tmp_path / "figs")]) == 0
    assert f"left out {run}: 1 finished episode(s), a curve needs 2" in capsys.readouterr().out
    assert main(["--compare", str(run), "--out", str(tmp_path / "figs2")]) == 2
    assert "no run with 2 finished episodes" in capsys.readouterr().err and not (tmp_path / "figs2").exists()
    # One periodic evaluation (the one at the first step of a short run) draws no seed band either.
    (run / "evaluations.csv").write_text(
        "timesteps,wall_s,score,n_crossed,worst_peak_pitch_deg,heights_crossed\n1,1,190,2,10,0.3\n"
    )
    assert plot_seed_curves([run], tmp_path / "bands.png") is None and not (tmp_path / "bands.png").exists()
