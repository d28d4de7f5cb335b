"""Figures a reader can read: coinciding controllers both visible, one palette, axis words, no phantom links."""

import matplotlib.pyplot as plt
import pytest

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
