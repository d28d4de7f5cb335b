"""Terrain perception: the ideal preset is exact, the others are seeded, accurate on the step, and honest."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from suspension.settings import SettingsError
from suspension.sim.rover import RoverSim
from suspension.sim.scene import WHEEL_RADIUS
from suspension.sim.terrain import StepTerrain
from suspension.task.loop import ClosedLoop
from suspension.task.perception import (
    PRESETS,
    FaceDetection,
    PerceptionSpec,
    TerrainPerception,
    find_faces,
    spec,
)
from suspension.task.scenario import Scenario

DT = Scenario().physics.control_dt
BIAS = math.radians(1.0)
BLACKOUT_STEP = 60
STEPS = 420
OVERREAD = 0.6
"""Control steps of the traversal: past the rear wheels clearing the face (about step 385)."""
PAIRS = {"front": (0, 3), "middle": (1, 4), "rear": (2, 5)}
"""Wheel indices of each pair, in the order of suspension.sim.scene.WHEELS."""
NOISELESS = dataclasses.replace(
    spec("lidar"),
    range_sigma=0.0,
    range_sigma_per_m=0.0,
    range_bias=0.0,
    dropout=0.0,
    mount_pitch_sigma_deg=0.0,
    odometry_scale_sigma=0.0,
    odometry_noise=0.0,
)


class Traversal:
    """One passive traversal of the 32 cm step with several perceptions attached to the same sim."""

    def __init__(self) -> None:
        sc = Scenario(imu_noise="ideal")
        sim = RoverSim(StepTerrain(), sc.plant(), actuation="passive")
        loop = ClosedLoop(sim, imu_noise="ideal", estimator="truth")
        self.perceptions = {
            "ideal": TerrainPerception("ideal"),
            **{f"lidar{s}": TerrainPerception("lidar") for s in range(3)},
            "lidar0_twin": TerrainPerception("lidar"),
            "lidar7": TerrainPerception("lidar"),
            "stereo0": TerrainPerception("stereo"),
            "clean": TerrainPerception(NOISELESS),
            "clean_biased": TerrainPerception(NOISELESS),
            "blackout": TerrainPerception("lidar"),
            "overread": TerrainPerception("lidar"),
            "dead_reckoning": TerrainPerception(
                dataclasses.replace(spec("lidar"), contact_relocalise=False, contact_odometry=False)
            ),
        }
        seeds = {"lidar1": 1, "lidar2": 2, "lidar7": 7}
        obs = loop.reset(seed=0)
        for name, p in self.perceptions.items():
            p.reset(seed=seeds.get(name, 0))
        # Odometry reading far too long (a gross scale error), so that it alone would retire the face early.
        self.perceptions["overread"].odometry_scale = OVERREAD
        self.observed: list[tuple[float, float]] = []
        self.out: dict[str, list[tuple[float, float]]] = {k: [] for k in self.perceptions}
        self.scans: dict[str, list[tuple[float, list[FaceDetection]]]] = {"clean": [], "clean_biased": []}
        self.blackout_state: list[tuple[float, float, float, int]] = []  # face s, odometry, distance, points
        self.odometry: list[tuple[float, float]] = []  # (odometry, true displacement) of lidar0
        self.odometry_mean: list[float] = []  # the same of dead_reckoning (the mean over the wheels)
        self.arrivals: dict[str, int] = {}
        self.contact_height: dict[str, float] = {}  # the arriving wheel's centre above the chassis centre, m
        face_x = sim.faces()[0].x
        x0 = float(sim.chassis_position()[0])
        for k in range(STEPS):
            if k > 0:
                obs = loop.step(None)
            if k == BLACKOUT_STEP:
                blk = self.perceptions["blackout"]
                blk.spec = dataclasses.replace(blk.spec, dropout=1.0)
            pitch, roll = sim.chassis_pitch_roll()
            self.observed.append((obs.distance, obs.obstacle_height))
            for name, p in self.perceptions.items():
                before = p.scans
                bias = BIAS if name == "clean_biased" else 0.0
                self.out[name].append(p.update(sim, pitch + bias, roll, DT if k else 0.0))
                if name in self.scans and p.scans > before:
                    d_true = face_x - float(sim.chassis_position()[0])
                    self.scans[name].append((d_true, p.last_detections))
            blk = self.perceptions["blackout"]
            d = self.out["blackout"][-1][0]
            self.blackout_state.append(
                (blk.faces[0].s if blk.faces else math.nan, blk.odometry, d, len(blk.last_points))
            )
            self.odometry.append((self.perceptions["lidar0"].odometry, float(sim.chassis_position()[0]) - x0))
            self.odometry_mean.append(self.perceptions["dead_reckoning"].odometry)
            xw = sim.wheel_positions()
            for pair, (a, b) in PAIRS.items():
                if pair not in self.arrivals and max(xw[a, 0], xw[b, 0]) >= face_x - WHEEL_RADIUS:
                    self.arrivals[pair] = k
                    self.contact_height[pair] = float(xw[a, 2] - sim.chassis_position()[2])


@pytest.fixture(scope="module")
def run() -> Traversal:
    return Traversal()


def test_ideal_matches_the_closed_loop_observation_bit_for_bit(run: Traversal) -> None:
    assert run.out["ideal"] == run.observed  # float ==, not approx
    assert any(d < 0 for d, _ in run.observed)  # the run went past the face: negative distances checked too


def test_same_seed_same_readings_other_seed_differs(run: Traversal) -> None:
    assert run.out["lidar0"] == run.out["lidar0_twin"]
    assert run.out["lidar0"] != run.out["lidar7"]


def test_reset_reproduces_a_run() -> None:
    def readings() -> list[tuple[float, float]]:
        sim = RoverSim(StepTerrain(approach=1.0))
        p = TerrainPerception("stereo")
        p.reset(seed=3)
        out = [p.update(sim, 0.0, 0.0, 0.0)]
        for _ in range(20):
            sim.step(None, 0.7)
            out.append(p.update(sim, *sim.chassis_pitch_roll(), DT))
        return out

    first, second = readings(), readings()
    assert first == second
    assert any(d < 50.0 for d, _ in first)


@pytest.mark.parametrize("name", ["lidar0", "lidar1", "lidar2"])
def test_lidar_within_targets_on_the_32cm_step(run: Traversal, name: str) -> None:
    est = np.array(run.out[name])
    truth = np.array(run.observed)
    approach = (truth[:, 0] <= 3.0) & (np.arange(len(truth)) < run.arrivals["front"])
    assert (est[approach, 0] < 50.0).all()
    err = est[approach] - truth[approach]
    assert math.sqrt(float(np.mean(err[:, 0] ** 2))) <= 0.02
    for pair in PAIRS:
        k = run.arrivals[pair]
        assert abs(est[k, 0] - truth[k, 0]) <= 0.02, pair
        assert abs(est[k, 1] - truth[k, 1]) <= 0.01, pair


def test_without_wheel_contact_the_rear_arrival_is_lost(run: Traversal) -> None:
    # The same lidar with odometry alone after the scan loses the face: the stalls' spin carries it off.
    est, truth = np.array(run.out["dead_reckoning"]), np.array(run.observed)
    k = run.arrivals["rear"]
    assert abs(est[k, 0] - truth[k, 0]) > 0.2
    k = run.arrivals["front"]
    assert abs(est[k, 0] - truth[k, 0]) <= 0.02  # the scan alone still holds the front arrival


def test_contact_odometry_does_not_count_the_stalls_spin(run: Traversal) -> None:
    odo, mean = np.array(run.odometry), np.array(run.odometry_mean)
    k = run.arrivals["rear"]
    assert abs(odo[k, 0] - odo[k, 1]) < 0.05 + 0.02 * odo[k, 1]
    assert mean[k] - odo[k, 1] > 0.4  # the mean over the wheels has over-read two stalls by then


def test_attitude_error_shows_in_the_contact_fix(run: Traversal) -> None:
    clean, biased, truth = (np.array(run.out[n]) for n in ("clean", "clean_biased", "ideal"))
    for pair in PAIRS:
        k = run.arrivals[pair]
        assert abs(clean[k, 0] - truth[k, 0]) < 0.003, pair
        # A nose-up error swings the contact point, below the chassis centre, forward: by -tan(bias) z.
        expected = -math.tan(BIAS) * run.contact_height[pair]
        assert expected > 0.003
        assert biased[k, 0] - clean[k, 0] == pytest.approx(expected, abs=0.0015), pair


def test_a_met_face_waits_for_the_rear_wheels(run: Traversal) -> None:
    # Odometry over-reading by 60 % puts the face behind the rear wheels before they reach it; the face is
    # kept because the rear wheels have not met it yet, and their contact then relocalises it.
    est, truth = np.array(run.out["overread"]), np.array(run.observed)
    k = run.arrivals["rear"]
    assert abs(est[k, 0] - truth[k, 0]) <= 0.02
    assert abs(est[k, 1] - truth[k, 1]) <= 0.01


def test_face_retired_when_the_rear_wheels_clear_it(run: Traversal) -> None:
    est, truth = np.array(run.out["lidar0"]), np.array(run.observed)
    start = run.arrivals["front"]
    true_gone = start + int(np.flatnonzero(truth[start:, 0] >= 50.0)[0])
    # Retired: the estimate moves on from the step (to the scan's next edge, or to none).
    est_gone = start + int(np.flatnonzero(np.abs(est[start:, 1] - 0.32) > 0.05)[0])
    assert true_gone < STEPS - 10
    assert abs(est_gone - true_gone) <= 5


def _single_scan_rms(preset: str, approach: float, seeds: int = 8) -> float:
    """RMS over seeds of one scan's face-distance error, the rover at rest ``approach`` m before the face."""
    sim = RoverSim(StepTerrain(approach=approach))
    d_true = sim.faces()[0].x - float(sim.chassis_position()[0])
    p = TerrainPerception(preset)
    errs = []
    for seed in range(seeds):
        p.reset(seed=seed)
        p.update(sim, *sim.chassis_pitch_roll(), 0.0)
        errs.append(p.last_detections[0].x - d_true if p.last_detections else math.inf)
    return math.sqrt(float(np.mean(np.square(errs))))


def test_stereo_error_grows_with_range() -> None:
    near, far = _single_scan_rms("stereo", 0.8), _single_scan_rms("stereo", 2.4)
    assert far > 2.0 * near
    assert far < 0.1  # still finds the face at 3 m from the chassis centre


def test_attitude_bias_shows_up_as_height_error(run: Traversal) -> None:
    clean = {round(d, 6): dets for d, dets in run.scans["clean"]}
    ratios = []
    near, far = [], []
    for d_true, dets in run.scans["clean_biased"]:
        base = clean[round(d_true, 6)]
        if not dets or not base or not 0.9 < d_true < 3.0:
            continue
        err = dets[0].height - base[0].height
        # Exactly tan(bias) times the horizontal separation of the ground and top points...
        assert err == pytest.approx(math.tan(BIAS) * (dets[0].top_x - dets[0].ground_x), abs=1e-3)
        # ...which is of the order of the range: a nose-up error lifts the far side.
        ratios.append(err / (d_true * math.tan(BIAS)))
        if d_true < 1.5:
            near.append(err)
        elif d_true > 2.4:
            far.append(err)
    assert len(ratios) > 20
    assert 0.3 < float(np.median(ratios)) < 1.5
    assert min(ratios) > 0.2
    assert np.mean(far) > 1.5 * np.mean(near)
    # Without the bias the same noiseless scan reads the step exactly.
    heights = [dets[0].height for d, dets in run.scans["clean"] if dets and 0.9 < d < 3.0]
    assert max(abs(h - 0.32) for h in heights) < 1e-3


def test_full_dropout_leaves_odometry_and_the_wheels(run: Traversal) -> None:
    state = np.array(run.blackout_state)
    latency_steps = round(spec("lidar").latency_s / DT)
    # Until a wheel meets the face, only odometry moves the estimate.
    after = state[BLACKOUT_STEP + latency_steps + 1 : run.arrivals["front"]]
    after = after[np.isfinite(after[:, 0])]
    assert len(after) > 100
    assert (after[:, 3] == 0).all()  # no returns at all
    assert np.ptp(after[:, 0]) == 0.0  # the mapped face never moves again
    np.testing.assert_allclose(after[:, 2] + after[:, 1], after[0, 0], rtol=0, atol=1e-12)  # d = s_face - odometry
    assert np.ptp(after[:, 2]) > 1.0  # and the distance did fall, by odometry
    before = state[BLACKOUT_STEP - 20 : BLACKOUT_STEP, 0]
    assert np.ptp(before) > 0.0  # while scanning, the face was being re-measured
    # With the scanner dark, the wheels' contact still finds the face at each arrival.
    est, truth = np.array(run.out["blackout"]), np.array(run.observed)
    k = run.arrivals["front"]
    assert abs(state[k, 0] - state[k - 1, 0]) > 0.01  # relocalised there
    for pair in PAIRS:
        k = run.arrivals[pair]
        assert abs(est[k, 0] - truth[k, 0]) <= 0.02, pair


def test_odometry_follows_the_wheels_on_flat_ground(run: Traversal) -> None:
    odo = np.array(run.odometry)
    k = run.arrivals["front"] - 10
    assert odo[k, 1] > 2.0
    assert abs(odo[k, 0] - odo[k, 1]) < 0.03 * odo[k, 1] + 0.03


def test_find_faces_on_synthetic_profiles() -> None:
    x = np.concatenate([np.linspace(0.5, 1.99, 30), np.full(8, 2.0), np.linspace(2.02, 3.0, 12)])
    z = np.concatenate([np.full(30, -0.5), np.linspace(-0.48, -0.22, 8), np.full(12, -0.2)])
    (face,) = find_faces(x, z, 0.08)
    assert face.x == pytest.approx(2.0)
    assert face.height == pytest.approx(0.3)
    assert find_faces(x, np.full_like(x, -0.5), 0.08) == []
    # A far return that happens to lie between the two levels is not part of this riser.
    (face,) = find_faces(np.append(x, 11.9), np.append(z, -0.35), 0.08)
    assert face.x == pytest.approx(2.0)
    # Two steps in one scan: both found, nearest first.
    x2 = np.concatenate([x, np.full(4, 3.5), np.linspace(3.55, 4.5, 8)])
    z2 = np.concatenate([z, np.linspace(-0.17, -0.08, 4), np.full(8, -0.05)])
    near, far = find_faces(x2, z2, 0.08)
    assert (near.x, far.x) == (pytest.approx(2.0), pytest.approx(3.5))
    assert (near.height, far.height) == (pytest.approx(0.3), pytest.approx(0.15))
    # A gentle ramp rising the same 30 cm over 1.5 m is a slope, not a face.
    ramp = np.interp(x, [0.5, 1.2, 2.7, 3.0], [-0.5, -0.5, -0.2, -0.2])
    assert find_faces(x, ramp, 0.08) == []
    # A drop: the edge is the last point on the upper level.
    xd = np.concatenate([np.linspace(0.5, 1.5, 30), np.linspace(2.2, 3.0, 10)])
    zd = np.concatenate([np.full(30, -0.5), np.full(10, -0.8)])
    (drop,) = find_faces(xd, zd, 0.08)
    assert drop.x == pytest.approx(1.5)
    assert drop.height == pytest.approx(-0.3)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("rays", 2),
        ("rays", 10.5),
        ("dropout", 1.5),
        ("rate_hz", 0.0),
        ("latency_s", -0.1),
        ("range_max", 0.1),
        ("elevation_bottom_deg", 0.0),
        ("odometry_noise", float("nan")),
        ("min_face_height", 0.0),
        ("contact_relocalise", 1),
        ("contact_odometry", "yes"),
    ],
)
def test_bad_preset_values_are_refused_with_the_field_named(field: str, value: object) -> None:
    with pytest.raises(SettingsError, match=field):
        PerceptionSpec("bad", **{field: value})  # type: ignore[arg-type]


def test_unknown_preset_is_refused() -> None:
    with pytest.raises(SettingsError, match="perception preset"):
        TerrainPerception("radar")
    assert PRESETS == ("ideal", "lidar", "stereo")
