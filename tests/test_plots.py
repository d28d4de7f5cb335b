"""Figures: every seed drawn, failures marked, limits and conventions labelled."""

import math

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from suspension.evaluation import plots
from suspension.evaluation import sweep as sw
from suspension.evaluation.harness import ControllerResult, evaluate
from suspension.task.loop import build_loop
from suspension.task.scenario import Scenario

# Passive stalls at the face on slippery ground; pid climbs it. A short run-up keeps the episodes fast.
SCEN = Scenario(friction=0.6, approach=0.6)


@pytest.fixture(scope="module")
def results():
    passive = evaluate("passive", SCEN, episodes=2)
    pid = evaluate("pid", SCEN, episodes=1)
    assert [plots.outcome(e.metrics) for e in passive.episodes] != ["crossed", "crossed"]
    assert plots.outcome(pid.episodes[0].metrics) == "crossed"
    mixed = ControllerResult("mixed", [pid.episodes[0], passive.episodes[0]])
    return [passive, pid, mixed]


def _legend_texts(fig):
    texts = []
    for ax in fig.axes:
        if ax.get_legend() is not None:
            texts += [t.get_text() for t in ax.get_legend().get_texts()]
    for leg in fig.legends:
        texts += [t.get_text() for t in leg.get_texts()]
    return texts


def _failure_markers(fig):
    return [
        ln
        for ax in fig.axes
        for ln in ax.get_lines()
        if ln.get_color() == plots.FAIL_COLOR and ln.get_marker() in plots.FAIL_MARKERS.values()
    ]


def test_pitch_figure_shows_every_seed_and_marks_failures(results):
    fig = plots.pitch_figure(results, SCEN, floor_deg=13.0)
    texts = _legend_texts(fig)
    assert any(t.startswith("passive, 2 seeds: 0/2 crossed") for t in texts), texts
    assert any(t.startswith("pid, 1 seed: 1/1 crossed") for t in texts), texts
    assert any(t.startswith("mixed, 2 seeds: 1/2 crossed") for t in texts), texts
    assert "paper's limit +/-20 deg" in texts
    assert "quasi-static floor +/-13.0 deg" in texts
    # One red marker at the end of each failed episode (two passive, one in the mixed result), its outcome named.
    ends = sorted((float(ln.get_xdata()[0]), float(ln.get_ydata()[0])) for ln in _failure_markers(fig))
    want = []
    for e in [*results[0].episodes, results[2].episodes[1]]:
        t = e.trace["t"]
        want.append((t[-1] - t[plots.face_index(e, SCEN)], math.degrees(e.trace["pitch_true"][-1])))
    assert np.allclose(ends, sorted(want))
    failed_outcome = plots.outcome(results[0].episodes[0].metrics)
    assert f"end of a failed episode (dashed): {failed_outcome} x3" in texts
    ax = fig.axes[0]
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--" and len(ln.get_xdata()) > 2]
    assert len(dashed) == 3  # each failed seed drawn on its own
    assert "face" in ax.get_xlabel() and "(s)" in ax.get_xlabel()
    assert "seeds 0-1" in ax.get_title()


def test_floor_only_when_given(results):
    texts = _legend_texts(plots.pitch_figure(results, SCEN))
    assert not any("floor" in t for t in texts)


def test_band_spans_the_crossed_seeds():
    scen = Scenario(step_height=0.1, approach=0.6)
    res = evaluate("pid", scen, episodes=2)
    fig = plots.pitch_figure([res], scen)
    bands = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1  # min-max shade over the two crossed seeds
    assert not _failure_markers(fig)
    assert any(t.startswith("pid, 2 seeds: 2/2 crossed") for t in _legend_texts(fig))


def test_face_alignment(results):
    """Time zero is when the front wheels reach the face: the axle is a wheel radius short of it there."""
    from suspension.sim.scene import WHEEL_RADIUS, front_axle_x

    ep = results[1].episodes[0]
    k = plots.face_index(ep, SCEN)
    face = SCEN.build_terrain(ep.seed).faces(front_axle_x())[0].x
    assert ep.trace["front_axle_x"][k] >= face - WHEEL_RADIUS > ep.trace["front_axle_x"][k - 1]
    flat = Scenario(terrain="rough", approach=0.6, time_limit=1.0)
    assert plots.face_index(evaluate("passive", flat).episodes[0], flat) is None


def test_speed_figure(results):
    fig = plots.speed_figure(results, SCEN)
    texts = _legend_texts(fig)
    assert f"commanded {SCEN.speed:.2f} m/s" in texts
    assert any(t.startswith("passive, 2 seeds: 0/2 crossed") for t in texts)
    assert len(_failure_markers(fig)) == 3
    assert "(m/s)" in fig.axes[0].get_ylabel()


def test_links_figure(results):
    fig = plots.links_figure(results, SCEN)
    assert len(fig.axes) == 2 * len(results)
    for ax in fig.axes:
        style = {ln.get_label(): ln.get_linestyle() for ln in ax.get_lines()}
        assert style["measured, left"] == "-" and style["measured, right"] == "--"
        limits = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if list(ln.get_ydata()) == [ln.get_ydata()[0]] * 2)
        assert any(math.isclose(y, 37.0) for y in limits) and any(math.isclose(y, -37.0) for y in limits)
    texts = _legend_texts(fig)
    assert "joint limit +/-37 deg" in texts
    assert "commanded, left" in texts  # pid commands; passive does not
    assert "rearward" in fig.get_suptitle()
    assert "lifts the front wheel" in fig.axes[0].get_title()
    assert "seed" in fig.axes[0].get_ylabel()
    assert len(_failure_markers(fig)) >= 2  # the passive row's worst seed failed, on both link panels


def test_link_sign_convention_matches_kinematics():
    """What the figure says + means, checked against the five-bar's forward kinematics."""
    from suspension.sim.kinematics import FiveBar, FiveBarGeometry

    bar = FiveBar(FiveBarGeometry.from_model(build_loop(Scenario(), "servo").sim.model))
    rest = bar.pose(0.0, 0.0)
    front = bar.pose(0.2, 0.0)
    rear = bar.pose(0.0, 0.2)
    assert front.F[1] > rest.F[1] + 0.02  # + on a front link lifts the front wheel
    assert front.B[0] < rest.B[0]  # lower end swings rearward
    assert rear.C[1] > rest.C[1] + 0.02 and rear.F[1] < rest.F[1] - 0.02  # rear +: middle up, front down
    assert rear.D[0] < rest.D[0]
    assert "lifts the front wheel" in plots.LINK_SIGN
    assert "lifts the middle wheel and lowers the front" in plots.LINK_SIGN


def test_pngs(results):
    for png in (
        plots.pitch_png(results, SCEN, floor_deg=12.0),
        plots.speed_png(results, SCEN),
        plots.links_png(results, SCEN),
    ):
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def _cells(values, failed_at):
    out = []
    for i, v in enumerate(values):
        for c, base in (("passive", 17.0), ("pid", 14.0)):
            ok = 1 if (c, v) == failed_at else 3
            out.append(sw.Cell(v, c, base + i, base + i - 0.5, base + i + 0.5, ok, 3))
    return out


def test_sweep_figure_axis_band_and_failures():
    spec = sw.Sweep.parse("step_height=0.1:0.3:0.1")
    cells = _cells(spec.values, ("pid", 0.2))
    fig = sw.plot_figure(cells, spec, "peak pitch (deg)", "t", limit=20.0, limit_label="paper's 20 deg limit")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "step height (m)"
    texts = _legend_texts(fig)
    assert "95% t interval of the mean over 3 seeds" in texts
    assert "a seed failed in this cell" in texts
    assert "paper's 20 deg limit" in texts
    assert "pid: 7/9 episodes crossed" in texts
    crosses = [ln for ln in ax.get_lines() if ln.get_color() == "red" and ln.get_marker() == "x"]
    assert len(crosses) == 1
    assert [t.get_text() for t in ax.texts] == ["1/3 crossed"]
    assert sw.plot_png(cells, spec, "peak pitch (deg)", "t")[:4] == b"\x89PNG"


def test_sweep_axis_labels_cover_every_field():
    assert set(sw.AXIS_LABELS) == set(sw.SWEEPABLE)
    spec = sw.Sweep.parse("imu_noise=ideal,bmi088")
    fig = sw.plot_figure(_cells(spec.values, None), spec, "peak pitch (deg)", "t")
    assert fig.axes[0].get_xlabel() == "IMU noise preset"
    assert not [ln for ln in fig.axes[0].get_lines() if ln.get_color() == "red"]
    assert np.allclose(fig.axes[0].get_xticks(), [0, 1])
