"""Terrain preview: the map's under ideal, the sensed one close to it under lidar, seeded, and harmless.

Harmless: the preview's rays and random stream must leave the face scan's distance and height (and the
physics) exactly as they are without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from suspension.controllers import make
from suspension.evaluation.harness import run_episode
from suspension.evaluation.metrics import TRACE_COLUMNS, episode_metrics
from suspension.sim.rover import RoverSim
from suspension.sim.scene import front_axle_x
from suspension.sim.terrain import StepTerrain
from suspension.task.loop import build_loop
from suspension.task.observation import Observation, observation_vector
from suspension.task.perception import TerrainPerception
from suspension.task.preview import (
    CELL_SAMPLES,
    PREVIEW_POINTS,
    PREVIEW_STEP,
    PREVIEW_X,
    map_preview,
    track_half,
)
from suspension.task.preview_map import PreviewMapper
from suspension.task.scenario import Scenario

DT = Scenario().physics.control_dt


def _drive(scenario: Scenario, seed: int, until: float) -> list[tuple[Observation, np.ndarray, np.ndarray]]:
    """Drive passively until the chassis is ``until`` m from the first face: (observation, pose, truth) each step."""
    loop = build_loop(scenario, "passive", seed)
    obs = loop.reset(seed=seed, speed=scenario.speed)
    face = loop.sim.faces()[0].x
    out = []
    while face - loop.sim.chassis_x() > until:
        obs = loop.step(None)
        pos = loop.sim.chassis_position()
        out.append((obs, pos, map_preview(loop.sim.terrain, pos)))
    return out


def test_grid_is_the_documented_one() -> None:
    assert PREVIEW_POINTS == 28 and PREVIEW_X.shape == (28,)
    assert PREVIEW_X[0] == pytest.approx(-0.7) and PREVIEW_X[-1] == pytest.approx(2.0)
    assert np.allclose(np.diff(PREVIEW_X), PREVIEW_STEP)
    assert track_half() == pytest.approx(0.34)


def test_ideal_preview_is_the_step_at_the_right_points() -> None:
    """Under ideal perception the step's top appears at the look-ahead cells past the face, nowhere else."""
    h = 0.32
    steps = _drive(Scenario(), seed=0, until=0.9)
    terrain = StepTerrain()
    face = terrain.faces(front_axle_x())[0].x
    sub = PREVIEW_STEP * ((np.arange(CELL_SAMPLES) + 0.5) / CELL_SAMPLES - 0.5)
    seen = 0
    for obs, pos, _ in steps[::10]:
        x, z = float(pos[0]), float(pos[2])
        # Independently of map_preview: each cell's share of samples past the face, times the step.
        share = ((x + PREVIEW_X[:, None] + sub[None, :]) >= face).mean(axis=1)
        expected = h * share - z
        for side in (0, 1):
            np.testing.assert_allclose(obs.preview[side], expected, atol=1e-12)
        first = int(np.searchsorted(PREVIEW_X, face - x - PREVIEW_STEP / 2))
        if 0 < first < PREVIEW_POINTS - 1:
            seen += 1
            # The first cell wholly past the face reads the top; the one wholly before it the ground.
            assert obs.preview[0, first + 1] == pytest.approx(h - z)
            assert obs.preview[0, first - 1] == pytest.approx(-z)
    assert seen >= 3  # the face was inside the window for part of the approach


def test_ideal_preview_sides_differ_on_the_asymmetric_step() -> None:
    h = 0.2
    steps = _drive(Scenario(terrain="asymmetric-step", step_height=h), seed=0, until=0.9)
    obs, pos, _ = steps[-1]
    z = float(pos[2])
    left, right = obs.preview
    assert left.max() == pytest.approx(h - z)  # the step under the left wheels
    np.testing.assert_allclose(right, -z, atol=1e-12)  # flat under the right ones


def test_preview_is_lazy_and_read_only_under_ideal() -> None:
    loop = build_loop(Scenario(), "passive", 0)
    obs = loop.reset(seed=0)
    assert callable(obs.preview_source)  # not computed until read
    assert obs.preview.shape == (2, PREVIEW_POINTS)
    with pytest.raises(ValueError):
        obs.preview[0, 0] = 1.0


def test_preview_is_not_in_the_policy_vectors() -> None:
    base = {"t": 0.0, "pitch": 0.01, "roll": -0.02, "pitch_rate": 0.0, "roll_rate": 0.0}
    bare = Observation(**base, distance=1.0, obstacle_height=0.32)
    with_preview = Observation(**base, distance=1.0, obstacle_height=0.32, preview_source=np.ones((2, 28)))
    assert np.isnan(bare.preview).all()
    for mode in ("paper", "full"):
        assert np.array_equal(observation_vector(bare, mode), observation_vector(with_preview, mode))


@pytest.fixture(scope="module")
def lidar_step() -> list[tuple[Observation, np.ndarray, np.ndarray]]:
    return _drive(Scenario(perception="lidar"), seed=0, until=0.55)


def test_lidar_preview_is_within_a_cm_of_the_map_on_the_step(
    lidar_step: list[tuple[Observation, np.ndarray, np.ndarray]],
) -> None:
    """Over the last 2.5 m of the approach (the metric's window) the RMS error is at most 1 cm, and the
    step's top is found where it is: the first cell above mid-height is the map's, +/- one."""
    face = StepTerrain().faces(front_axle_x())[0].x
    window = [(obs, pos, truth) for obs, pos, truth in lidar_step if face - pos[0] <= 2.5]
    err = np.array([obs.preview - truth for obs, _, truth in window])
    assert math.sqrt(float(np.mean(err**2))) <= 0.01
    for obs, pos, truth in window[::15]:
        mid = -float(pos[2]) + 0.16
        for side in (0, 1):
            if (truth[side] > mid).any():
                assert abs(int(np.argmax(obs.preview[side] > mid)) - int(np.argmax(truth[side] > mid))) <= 1


def test_lidar_preview_tells_the_sides_apart_on_the_asymmetric_step() -> None:
    h = 0.2
    steps = _drive(Scenario(terrain="asymmetric-step", step_height=h, perception="lidar"), seed=1, until=0.7)
    obs, _, truth = steps[-1]
    # The left track climbs by the step's height within the window; the right one stays flat.
    assert obs.preview[0, -8:].mean() - obs.preview[0, :5].mean() == pytest.approx(h, abs=0.02)
    assert abs(obs.preview[1, -8:].mean() - obs.preview[1, :5].mean()) < 0.02
    assert np.abs(obs.preview - truth).max() < 0.1


def _static_preview(pitch_error: float) -> tuple[np.ndarray, np.ndarray]:
    """The lidar preview of a rover standing still on flat ground, fed its true attitude plus ``pitch_error``."""
    sim = RoverSim(StepTerrain(approach=10.0), actuation="passive")
    for _ in range(30):  # settle on the springs
        sim.step(None, 0.0)
    perception = TerrainPerception("lidar")
    perception.reset(seed=3)
    pitch, roll = sim.chassis_pitch_roll()
    for k in range(25):
        perception.update(sim, pitch + pitch_error, roll, 0.0 if k == 0 else DT)
    return perception.preview_map.preview, map_preview(sim.terrain, sim.chassis_position())


def test_points_are_levelled_by_the_estimated_attitude() -> None:
    """With the true attitude the flat ground reads flat; a pitch error tilts the preview by about x tan(delta)
    about the wheels (which register the map), as the module docstring says."""
    est, truth = _static_preview(0.0)
    assert np.abs(est - truth).max() < 0.015
    delta = math.radians(2.0)
    tilted, _ = _static_preview(delta)
    slope = np.polyfit(PREVIEW_X[PREVIEW_X > 0.8], (tilted - est)[:, PREVIEW_X > 0.8].mean(axis=0), 1)[0]
    assert slope == pytest.approx(math.tan(delta), rel=0.3)


def test_same_seed_same_preview_other_seed_differs() -> None:
    a = _drive(Scenario(perception="lidar"), seed=4, until=1.5)
    b = _drive(Scenario(perception="lidar"), seed=4, until=1.5)
    c = _drive(Scenario(perception="lidar"), seed=5, until=1.5)
    assert all(np.array_equal(x[0].preview, y[0].preview) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1][0].preview, c[-1][0].preview)


def test_the_preview_leaves_the_face_estimate_and_the_physics_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """A lidar episode with the preview's scans and updates switched off gives the same distance and height
    estimates and the same motion, bit for bit: its rays and random draws touch nothing else."""
    import dataclasses

    from suspension.controllers.pid import PIDController, PIDSettings

    # A PID that reads no preview (its face gate off; the shipped one reads it, and acts on it).
    shipped = PIDSettings.load()
    blind = dataclasses.replace(shipped, terrain=dataclasses.replace(shipped.terrain, gate=False))
    scenario = Scenario(perception="lidar")
    with_preview = run_episode(PIDController(settings=blind), scenario, 2)
    monkeypatch.setattr(PreviewMapper, "scan", lambda self, *a, **k: None)
    monkeypatch.setattr(PreviewMapper, "update", lambda self, *a, **k: np.zeros((2, PREVIEW_POINTS)))
    without = run_episode(PIDController(settings=blind), scenario, 2)
    for col in ("distance_est", "height_est", "x", "pitch_true", "link_fl", "torque_rr"):
        assert np.array_equal(with_preview.trace[col], without.trace[col]), col
    assert np.array_equal(with_preview.qpos, without.qpos)
    # Switched off, the preview stays unknown (NaN) and so does its error; on, it is measured.
    assert math.isnan(without.metrics["perc_profile_rms_err_cm"])
    assert with_preview.metrics["perc_profile_rms_err_cm"] < 1.0


def test_profile_metric_is_the_rms_over_the_approach() -> None:
    """perc_profile_rms_err_cm: the RMS of profile_err over the approach (chassis within 2.5 m of the face,
    to the front wheels' arrival), in cm; outside the window nothing counts; without a face every step."""
    n = 200
    tr = {c: np.zeros(n) for c in TRACE_COLUMNS}
    tr["t"] = np.arange(n) * DT
    face = 5.0
    tr["distance_true"] = np.linspace(4.0, -1.0, n)
    tr["front_axle_x"] = face - 0.15 - tr["distance_true"] + 0.5  # the front wheels arrive at distance 0.5
    # The approach, as the metric defines it: from the chassis within 2.5 m of the face to the front wheels'
    # arrival (front axle within a wheel radius of the face), that step included.
    start = int(np.flatnonzero(tr["distance_true"] <= 2.5)[0])
    arrival = int(np.flatnonzero(tr["front_axle_x"] >= face - 0.15)[0])
    approach = (np.arange(n) >= start) & (np.arange(n) <= arrival)
    tr["profile_err"] = np.where(approach, np.where(np.arange(n) % 2 == 0, 0.01, 0.02), 0.5)
    m = episode_metrics(tr, face_x=face, cross_index=None, outcome="timeout")
    assert m["perc_profile_rms_err_cm"] == pytest.approx(100.0 * math.sqrt(np.mean(tr["profile_err"][approach] ** 2)))
    flat = episode_metrics(tr, face_x=None, cross_index=None, outcome="timeout")
    assert flat["perc_profile_rms_err_cm"] == pytest.approx(100.0 * math.sqrt(np.mean(tr["profile_err"] ** 2)))


def test_ideal_episode_reports_a_zero_profile_error() -> None:
    ep = run_episode(make("passive"), Scenario(time_limit=2.0), 0)
    assert ep.metrics["perc_profile_rms_err_cm"] == 0.0
    assert np.all(ep.trace["profile_err"] == 0.0)


def test_the_env_skips_the_preview_and_trains_on_the_same_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    """The env senses no preview (no policy observation reads it): the same observations and rewards as with it."""
    from suspension.envs import StepTraversalEnv
    from suspension.task.perception import TerrainPerception

    def rollout() -> tuple[list[np.ndarray], list[float], float]:
        env = StepTraversalEnv(protocol="field")
        obs, _ = env.reset(seed=3)
        seen, rewards = [obs], []
        for k in range(60):
            obs, r, term, trunc, _ = env.step(np.full(4, 0.3 * math.sin(k / 7.0), dtype=np.float32))
            seen.append(obs)
            rewards.append(float(r))
            if term or trunc:
                break
        preview = np.asarray(env.loop.perception.preview_map.preview)
        sensed = float(np.max(np.abs(preview[np.isfinite(preview)]))) if np.isfinite(preview).any() else math.nan
        env.close()
        return seen, rewards, sensed

    skipped, r_skipped, p_skipped = rollout()
    assert math.isnan(p_skipped)  # skipped: the preview stays unknown
    monkeypatch.setattr(
        TerrainPerception, "sense_preview", property(lambda self: True, lambda self, v: None), raising=False
    )
    sensed, r_sensed, p_sensed = rollout()
    assert math.isfinite(p_sensed)
    assert r_skipped == r_sensed
    assert all(np.array_equal(a, b) for a, b in zip(skipped, sensed, strict=True))


def test_a_hole_behind_a_seen_drop_edge_reads_the_lowest_wall_return() -> None:
    """A ditch's unseen floor: after a located drop edge, the gap reads its far wall's lowest return, not level.

    Without the edge (a step's riser returns scattered onto its own top by range noise) the gap keeps the
    step-or-ramp fill: the rule must not invent holes on steps.
    """
    from suspension.task.preview_fill import _fill

    n = 12
    h = np.full((1, n), 0.2)  # a platform at 0.2 m ...
    known = np.ones((1, n), dtype=bool)
    known[0, 3:9] = False  # ... with cells 3-8 unseen: the ditch
    riser = np.zeros((1, n))
    riser[0, 7:9] = 1.0  # the far wall's returns in cells 7-8
    low = np.full((1, n), np.inf)
    low[0, 7:9] = (0.05, 0.12)  # the lowest at 5 cm: the floor is at or below it
    edge = np.zeros((1, n), dtype=bool)
    edge[0, 2] = True  # the near edge, located at the last platform cell
    filled = _fill(h, known, riser, low, edge)
    assert np.allclose(filled[0, 3:9], 0.05) and np.allclose(filled[0, known[0]], 0.2)
    # No located edge: level fill across the gap (the face stands where its evidence is, both sides 0.2 m).
    assert np.allclose(_fill(h, known, riser, low, np.zeros_like(edge)), 0.2)
    assert np.array_equal(_fill(h, known, riser, low, np.zeros_like(edge)), _fill(h, known, riser))
