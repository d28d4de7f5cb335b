"""IMU noise model and attitude estimators: statistics, Riccati, convergence, conventions, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from suspension.estimation.base import Estimate, Estimator, ImuSample, update_many
from suspension.estimation.factory import DEFAULT_ESTIMATOR, ESTIMATORS, make_estimator
from suspension.estimation.imu import PRESETS, ImuNoise, spec
from suspension.estimation.kalman import (
    GRAVITY,
    AccelTiltEstimator,
    AttitudeKalmanFilter,
    KalmanSettings,
    load_settings,
    tilt_from_accel,
)
from suspension.evaluation.harness import run_episode
from suspension.settings import SettingsError
from suspension.sim.rover import RoverSim, euler_from_xmat
from suspension.task.loop import ClosedLoop
from suspension.task.scenario import Scenario

HZ = 200.0
DT = 1.0 / HZ
NOISY = [p for p in PRESETS if p != "ideal"]


def _rotation(pitch: float, roll: float, yaw: float = 0.0) -> np.ndarray:
    """Body-to-world rotation for the project's angles (pitch nose-up = -rotation about +y)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(-pitch), math.sin(-pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _still(pitch: float = 0.0, roll: float = 0.0) -> ImuSample:
    accel = _rotation(pitch, roll).T @ np.array([0.0, 0.0, GRAVITY])
    return ImuSample(np.zeros(3), accel, DT)


# ---------------------------------------------------------------- noise model
def test_presets_listed_with_datasheet_figures() -> None:
    assert set(PRESETS) == {"ideal", "bmi088", "mpu6050", "adis16470"}
    assert spec("ideal").is_ideal
    deg = math.pi / 180.0
    assert spec("bmi088").gyro_density == pytest.approx(0.014 * deg)
    assert spec("bmi088").accel_density == pytest.approx(175e-6 * 9.80665)
    assert spec("mpu6050").gyro_density == pytest.approx(0.005 * deg)
    assert spec("mpu6050").accel_density == pytest.approx(400e-6 * 9.80665)
    assert spec("mpu6050").gyro_bias > 10 * spec("bmi088").gyro_bias  # "large turn-on bias"
    assert spec("adis16470").gyro_density == pytest.approx(0.008 * deg)
    assert spec("adis16470").accel_density == pytest.approx(100e-6 * 9.80665)


def test_unknown_preset_is_a_clear_error() -> None:
    with pytest.raises(SettingsError, match=r"'nope'.*ideal, bmi088"):
        ImuNoise("nope")
    with pytest.raises(SettingsError, match="nope"):
        Scenario(imu_noise="nope")


def test_ideal_is_pass_through() -> None:
    clean = np.random.default_rng(1).standard_normal((10, 6))
    noise = ImuNoise("ideal", HZ)
    noise.reset(seed=3)
    np.testing.assert_array_equal(noise.corrupt(clean), clean)


@pytest.mark.parametrize("preset", NOISY)
def test_white_noise_matches_density(preset: str) -> None:
    """Variance over a long still run equals (density * sqrt(rate))^2 within 10%."""
    s = spec(preset)
    noise = ImuNoise(preset, HZ)
    noise.reset(seed=11)
    out = noise.corrupt(np.zeros((60_000, 6)))  # 5 minutes
    std = out.std(axis=0)  # removes the turn-on bias; the walk is far below the white noise here
    np.testing.assert_allclose(std[:3], s.gyro_sigma(HZ), rtol=0.10)
    np.testing.assert_allclose(std[3:], s.accel_sigma(HZ), rtol=0.10)


@pytest.mark.parametrize("preset", NOISY)
def test_turn_on_bias_and_walk_match_spec(preset: str) -> None:
    """Across seeds the turn-on bias has the preset's sigma, and the walk grows as K sqrt(t)."""
    s = spec(preset)
    n_seeds, n_steps = 400, 2_000
    turn_on = np.empty((n_seeds, 6))
    walked = np.empty((n_seeds, 6))
    noise = ImuNoise(preset, HZ)
    zeros = np.zeros((n_steps, 6))
    for i in range(n_seeds):
        noise.reset(seed=i)
        turn_on[i] = noise.bias
        noise.corrupt(zeros)
        walked[i] = noise.bias - turn_on[i]
    np.testing.assert_allclose(turn_on[:, :3].std(), s.gyro_bias, rtol=0.10)
    np.testing.assert_allclose(turn_on[:, 3:].std(), s.accel_bias, rtol=0.10)
    t = n_steps * DT
    np.testing.assert_allclose(walked[:, :3].std(), s.gyro_bias_walk * math.sqrt(t), rtol=0.10)
    np.testing.assert_allclose(walked[:, 3:].std(), s.accel_bias_walk * math.sqrt(t), rtol=0.10)


def test_seeds_reproduce_bit_for_bit() -> None:
    clean = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, GRAVITY], (500, 1))
    a, b, c = ImuNoise("bmi088", HZ), ImuNoise("bmi088", HZ), ImuNoise("bmi088", HZ)
    a.reset(seed=5)
    b.reset(seed=5)
    c.reset(seed=6)
    first = np.concatenate([a.corrupt(clean[:4]), a.corrupt(clean[4:])])
    np.testing.assert_array_equal(first, np.concatenate([b.corrupt(clean[:4]), b.corrupt(clean[4:])]))
    assert not np.array_equal(first, c.corrupt(clean))
    a.reset(seed=5)  # reset restarts the same realisation
    np.testing.assert_array_equal(first, a.corrupt(clean))


@pytest.mark.parametrize("preset", NOISY)
def test_noise_is_the_row_by_row_realisation_however_the_calls_split(preset: str) -> None:
    """Drawn ahead in blocks, the noise equals a row-by-row reference bit for bit, for any split into calls.

    The reference draws the turn-on bias, then per row 12 normals (walk, white) and
    adds ``b_k = b_{k-1} + K sqrt(dt) w_k`` and ``white * v_k + b_k`` (the module's equations).
    """
    s = spec(preset)
    rng_clean = np.random.default_rng(0)
    clean = rng_clean.standard_normal((700, 6))
    ref_rng = np.random.default_rng(9)
    bias = np.array([s.gyro_bias] * 3 + [s.accel_bias] * 3) * ref_rng.standard_normal(6)
    walk = np.array([s.gyro_bias_walk] * 3 + [s.accel_bias_walk] * 3) * math.sqrt(DT)
    white = np.array([s.gyro_sigma(HZ)] * 3 + [s.accel_sigma(HZ)] * 3)
    expected, biases = [], []
    for row in clean:
        draw = ref_rng.standard_normal(12)
        bias = walk * draw[:6] + bias
        expected.append(row + (white * draw[6:] + bias))
        biases.append(bias)
    noise = ImuNoise(preset, HZ)
    for sizes in ([700], [4] * 175, [1, 3, 0, 64, 65, 4, 200, 63, 300]):
        noise.reset(seed=9)
        got, start = [], 0
        for n in sizes:
            got.append(noise.corrupt(clean[start : start + n]))
            start += n
            if n:
                np.testing.assert_array_equal(noise.bias, biases[start - 1])  # the bias of the last row taken
        assert start == len(clean)
        np.testing.assert_array_equal(np.concatenate(got), np.array(expected))


# ---------------------------------------------------------------- conventions
@pytest.mark.parametrize(("pitch", "roll"), [(0.3, 0.0), (-0.2, 0.0), (0.0, 0.25), (0.2, -0.3)])
def test_accel_tilt_matches_sim_euler_convention(pitch: float, roll: float) -> None:
    rot = _rotation(pitch, roll, yaw=0.4)
    p, r, _ = euler_from_xmat(rot)
    assert (p, r) == pytest.approx((pitch, roll))
    accel = rot.T @ np.array([0.0, 0.0, GRAVITY])
    assert tilt_from_accel(*accel) == pytest.approx((pitch, roll))


def test_nose_up_gyro_raises_pitch() -> None:
    kf = AttitudeKalmanFilter(spec("bmi088"), HZ)
    kf.update(_still())
    est = kf.update(ImuSample(np.array([0.0, -0.5, 0.0]), np.array([0.0, 0.0, 0.0]), DT))  # free fall: gyro only
    assert est.pitch > 0.0
    assert est.pitch_rate == pytest.approx(0.5, rel=0.05)


# ---------------------------------------------------------------- estimators
def test_factory_builds_every_estimator() -> None:
    assert DEFAULT_ESTIMATOR in ESTIMATORS
    for name in ESTIMATORS:
        est = make_estimator(name, imu_hz=HZ, preset="bmi088", truth=lambda: _still_estimate())
        assert isinstance(est, Estimator)
        est.reset(seed=0)
        out = est.update(_still(0.1, 0.0))
        assert out.covariance.shape == (2, 2)
    with pytest.raises(SettingsError, match="estimator='nope'"):
        make_estimator("nope", imu_hz=HZ, preset="bmi088", truth=_still_estimate)


def _still_estimate():  # type: ignore[no-untyped-def]
    from suspension.estimation.base import Estimate

    return Estimate(0.1, 0.0, 0.0, 0.0)


def test_settings_yaml_matches_defaults() -> None:
    assert load_settings() == KalmanSettings()
    with pytest.raises(SettingsError):
        KalmanSettings(gate_probability=1.5)


def test_static_tilt_converges_from_level_prior() -> None:
    kf = AttitudeKalmanFilter(spec("ideal"), HZ)
    sample = _still(math.radians(8.0), math.radians(-5.0))
    for _ in range(2_000):
        est = kf.update(sample)
    assert est.pitch == pytest.approx(math.radians(8.0), abs=1e-6)
    assert est.roll == pytest.approx(math.radians(-5.0), abs=1e-6)


def _level_filter(**settings: float) -> AttitudeKalmanFilter:
    kf = AttitudeKalmanFilter(spec("bmi088"), HZ, KalmanSettings(**settings))
    for _ in range(2_000):
        kf.update(_still())
    return kf


@pytest.mark.parametrize("grow", [True, False])
def test_a_gap_lets_the_accelerometer_relevel_at_once(grow: bool) -> None:
    # One second without samples while the chassis pitched 8 deg: with the covariance grown over the gap
    # the first 0.1 s of readings re-level the estimate; without (sigma 0) the gate holds it back.
    kf = _level_filter(gap_rate_sigma_deg_s=20.0 if grow else 0.0)
    x0 = kf.x.copy()
    kf.gap(1.0)
    assert np.array_equal(kf.x, x0)  # the state stays, only its covariance grows
    if grow:
        assert kf.P[0, 0] >= math.radians(20.0) ** 2
    for _ in range(20):
        est = kf.update(_still(math.radians(8.0)))
    err = abs(math.degrees(est.pitch) - 8.0)
    assert err < 0.5 if grow else err > 4.0


def test_gap_rejects_a_negative_duration() -> None:
    kf = AttitudeKalmanFilter(spec("bmi088"), HZ)
    with pytest.raises(ValueError, match="out of range"):
        kf.gap(-0.1)


@pytest.mark.parametrize("limit", [250.0, 1e5])
def test_an_implausible_gyro_reading_is_not_integrated(limit: float) -> None:
    # Four samples of a 300 deg/s spike on every axis would tilt the estimate by up to 6 deg.
    kf = _level_filter(max_rate_deg_s=limit)
    spike = ImuSample(np.full(3, math.radians(300.0)), _still().accel, DT)
    for _ in range(4):
        est = kf.update(spike)
    moved = abs(math.degrees(est.pitch))
    assert (moved < 0.1 and kf.gaps == 4) if limit < 300.0 else (moved > 2.0 and kf.gaps == 0)


def test_gyro_bias_is_learned_at_rest() -> None:
    bias = np.radians([0.5, -0.8, 0.0])
    kf = AttitudeKalmanFilter(spec("bmi088"), HZ)
    for _ in range(4_000):  # 20 s still
        est = kf.update(ImuSample(bias, np.array([0.0, 0.0, GRAVITY]), DT))
    np.testing.assert_allclose(kf.gyro_bias[:2], bias[:2], atol=math.radians(0.01))
    assert abs(est.pitch_rate) < math.radians(0.01)


@pytest.mark.parametrize(("preset", "steps"), [("bmi088", 160_000), ("mpu6050", 30_000)])
def test_stationary_covariance_settles_to_dare(preset: str, steps: int) -> None:
    """On a still, level rover P converges to the discrete algebraic Riccati solution.

    The filter's ``P_prior`` (after predict) is the a-priori covariance that the
    DARE ``X = F X F' - F X H'(H X H' + R)^-1 H X F' + Q`` describes (scipy's
    form with a = F', b = H'); its ``P`` after update is the a-posteriori
    ``X - X H'(H X H' + R)^-1 H X``. At level the z-gyro bias is unobservable
    (it only enters through tan(pitch)), so the DARE is taken on the other four
    states and the z-bias variance is checked to grow as p0 + n q.
    """
    kf = AttitudeKalmanFilter(spec(preset), HZ)
    level = _still()
    for _ in range(steps):
        kf.update(level)
    m = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    f = np.eye(5)
    f[:2, 2:] = -DT * m
    q = np.zeros((5, 5))
    q[:2, :2] = DT * kf.gyro_density**2 * (m @ m.T)
    q[2:, 2:] = np.eye(3) * DT * kf.bias_walk**2
    h = np.hstack([np.eye(2), np.zeros((2, 3))])
    r = np.eye(2) * kf.r_sensor
    i4 = np.arange(4)
    f4, q4, h4 = f[np.ix_(i4, i4)], q[np.ix_(i4, i4)], h[:, i4]
    prior = solve_discrete_are(f4.T, h4.T, q4, r)
    post = prior - prior @ h4.T @ np.linalg.solve(h4 @ prior @ h4.T + r, h4 @ prior)
    scale = np.sqrt(np.outer(np.diag(prior), np.diag(prior)))
    np.testing.assert_allclose(kf.P_prior[np.ix_(i4, i4)] / scale, prior / scale, atol=2e-3)
    scale = np.sqrt(np.outer(np.diag(post), np.diag(post)))
    np.testing.assert_allclose(kf.P[np.ix_(i4, i4)] / scale, post / scale, atol=2e-3)
    assert kf.P[4, 4] == pytest.approx(kf.p0[4, 4] + (steps - 1) * q[4, 4], rel=1e-9)
    np.testing.assert_allclose(kf.P[4, :4], 0.0, atol=1e-20)


def _passive_loop(preset: str, estimator: str) -> ClosedLoop:
    sc = Scenario(imu_noise=preset)
    sim = RoverSim(sc.build_terrain(), sc.plant(), actuation="passive")
    return ClosedLoop(sim, imu_noise=preset, estimator=estimator)


def test_ideal_imu_estimate_converges_to_truth_over_the_traversal() -> None:
    from suspension.controllers import make

    loop = _passive_loop("ideal", "kalman")
    ep = run_episode(make("passive"), Scenario(imu_noise="ideal"), 0, loop)
    err = np.degrees(np.abs(ep.trace["pitch_est"] - ep.trace["pitch_true"]))
    t = ep.trace["t"]
    assert ep.metrics["crossed"]
    assert np.max(err[t > 1.0]) < 0.3  # after the start-up drop, through the whole climb
    assert np.max(err[-25:]) < 0.05  # settled on top
    roll_err = np.degrees(np.abs(ep.trace["roll_est"] - ep.trace["roll_true"]))
    assert np.max(roll_err[t > 1.0]) < 0.1


def test_kalman_beats_accel_tilt_in_the_closed_loop() -> None:
    from suspension.controllers import make

    sc = Scenario(imu_noise="bmi088")
    kal = run_episode(make("passive"), sc, 0, _passive_loop("bmi088", "kalman")).metrics
    acc = run_episode(make("passive"), sc, 0, _passive_loop("bmi088", "accel_tilt")).metrics
    assert kal["est_pitch_rms_err_deg"] < 0.1 * acc["est_pitch_rms_err_deg"]
    assert kal["est_pitch_peak_err_deg"] < acc["est_pitch_peak_err_deg"]


def test_closed_loop_with_noise_reproduces_bit_for_bit() -> None:
    from suspension.controllers import make

    sc = Scenario(imu_noise="bmi088", time_limit=3.0)
    runs = [run_episode(make("passive"), sc, seed, _passive_loop("bmi088", "kalman")) for seed in (4, 4, 5)]
    np.testing.assert_array_equal(runs[0].trace["pitch_est"], runs[1].trace["pitch_est"])
    np.testing.assert_array_equal(runs[0].trace["roll_est"], runs[1].trace["roll_est"])
    assert not np.array_equal(runs[0].trace["pitch_est"], runs[2].trace["pitch_est"])


def test_accel_tilt_reports_sensor_covariance() -> None:
    est = AccelTiltEstimator(spec("bmi088"), HZ)
    out = est.update(_still(0.2, 0.1))
    assert (out.pitch, out.roll) == pytest.approx((0.2, 0.1))
    var = (spec("bmi088").accel_sigma(HZ) / GRAVITY) ** 2
    np.testing.assert_allclose(out.covariance, np.eye(2) * var)


# ---------------------------------------------------------------- filterpy equivalence and batching
class _ThroughKalmanFilterObject(AttitudeKalmanFilter):
    """The same filter stepped through filterpy's ``KalmanFilter`` object (its predict/update methods)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        from filterpy.kalman import KalmanFilter

        self._ref = KalmanFilter(dim_x=5, dim_z=2, dim_u=3)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._ref.H = self.H

    def _predict(self) -> None:
        kf = self._ref
        kf.x, kf.P = self.x, self.P
        kf.predict(u=self._u, B=self._B, F=self._F, Q=self._Q)
        self.x, self.P = kf.x, kf.P

    def _correct(self) -> None:
        kf = self._ref
        kf.x, kf.P = self.x, self.P
        kf.update(self._z, R=self._R)
        self.x, self.P = kf.x, kf.P


def _hard_imu(n: int, seed: int = 0) -> np.ndarray:
    """Noisy rows that exercise every branch: tilts, turns, impacts (skipped readings) and outliers (gated)."""
    rng = np.random.default_rng(seed)
    rows = np.empty((n, 6))
    for k in range(n):
        pitch, roll = 0.3 * math.sin(0.01 * k), 0.2 * math.sin(0.007 * k)
        rows[k, :3] = rng.normal(0.0, 0.3, 3)
        rows[k, 3:] = _rotation(pitch, roll).T @ np.array([0.0, 0.0, GRAVITY]) + rng.normal(0.0, 0.05, 3)
        if k % 97 < 5:
            rows[k, 3:] += rng.normal(0.0, 12.0, 3)  # an impact: |a| far from g, some readings skipped
        if k % 131 == 0:
            rows[k, 3] += 3.0  # a lateral jolt with |a| near g: caught by the innovation gate
    return rows


@pytest.mark.parametrize("preset", ["bmi088", "mpu6050", "ideal"])
def test_functional_filterpy_steps_equal_the_kalman_filter_object_bit_for_bit(preset: str) -> None:
    fast, ref = AttitudeKalmanFilter(spec(preset), HZ), _ThroughKalmanFilterObject(spec(preset), HZ)
    rows = _hard_imu(1500)
    skipped = gated = 0
    for period in np.array_split(rows, 375):  # 4 rows per call, as a control period
        a = fast.update_many(period, DT)
        b = ref.update_many(period, DT)
        assert fast._departure == max(fast._history)  # the incrementally kept window maximum is exact
        skipped += fast._departure >= GRAVITY
        gated += fast._R[0, 1] != 0.0
        assert (a.pitch, a.roll, a.pitch_rate, a.roll_rate) == (b.pitch, b.roll, b.pitch_rate, b.roll_rate)
        assert np.array_equal(a.covariance, b.covariance)
    assert np.array_equal(fast.x, ref.x) and np.array_equal(fast.P, ref.P)
    assert skipped > 0 and gated > 0  # both guards were exercised


def test_memoryless_estimators_update_many_equals_update_per_sample() -> None:
    rows = _hard_imu(403, seed=1)
    truth = Estimate(0.1, -0.2, 0.3, -0.4)
    for name in ESTIMATORS:
        one = make_estimator(name, imu_hz=HZ, preset="mpu6050", truth=lambda: truth)
        many = make_estimator(name, imu_hz=HZ, preset="mpu6050", truth=lambda: truth)
        for chunk in np.array_split(rows, 101):  # 4 rows per call, as a control period
            for row in chunk:
                want = one.update(ImuSample(row[:3], row[3:], DT))
            got = many.update_many(chunk, DT)  # type: ignore[attr-defined]
            if name == "kalman":
                continue  # one correction per call: compared with the per-sample filter below
            assert (got.pitch, got.roll, got.pitch_rate, got.roll_rate) == (
                want.pitch,
                want.roll,
                want.pitch_rate,
                want.roll_rate,
            ), name
            assert np.array_equal(got.covariance, want.covariance), name
        with pytest.raises(ValueError, match=r"shape \(n, 6\) with n >= 1, got \(0, 6\)"):
            many.update_many(np.zeros((0, 6)), DT)  # type: ignore[attr-defined]
        with pytest.raises(ValueError, match=r"got \(4, 5\)"):
            many.update_many(np.zeros((4, 5)), DT)  # type: ignore[attr-defined]


def test_one_row_period_is_update() -> None:
    one, many = AttitudeKalmanFilter(spec("bmi088"), HZ), AttitudeKalmanFilter(spec("bmi088"), HZ)
    for row in _hard_imu(200, seed=2):
        want = one.update(ImuSample(row[:3], row[3:], DT))
        got = many.update_many(row[None, :], DT)
        assert (got.pitch, got.roll, got.pitch_rate, got.roll_rate) == (
            want.pitch,
            want.roll,
            want.pitch_rate,
            want.roll_rate,
        )
        assert np.array_equal(got.covariance, want.covariance)


def _tilting_imu(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Noisy bmi088-like rows of a chassis pitching and rolling smoothly (gravity only), and the true angles."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    pitch, roll = 0.25 * np.sin(2.0 * t), 0.15 * np.sin(1.3 * t + 0.4)
    pitch_dot, roll_dot = 0.5 * np.cos(2.0 * t), 0.195 * np.cos(1.3 * t + 0.4)
    rows = np.empty((n, 6))
    sigma_g, sigma_a = spec("bmi088").gyro_sigma(HZ), spec("bmi088").accel_sigma(HZ)
    for k in range(n):
        # Body rates with wz = 0 that produce these Euler rates (euler_rates inverted).
        ts, r = -pitch[k], roll[k]
        wy = -pitch_dot[k] / math.cos(r)
        wx = roll_dot[k] - math.sin(r) * wy * math.tan(ts)
        rows[k, :3] = np.array([wx, wy, 0.0]) + rng.normal(0.0, sigma_g, 3)
        rows[k, 3:] = _rotation(pitch[k], roll[k]).T @ np.array([0.0, 0.0, GRAVITY]) + rng.normal(0.0, sigma_a, 3)
    return rows, np.stack([pitch, roll], axis=1)


def test_a_period_filter_tracks_as_well_as_a_per_sample_filter() -> None:
    # The claim behind one correction per control period: pre-integrating the gyro and averaging the
    # accelerometer lose nothing of note against a correction on every sample.
    rows, truth = _tilting_imu(4000, seed=3)
    per_sample, per_period = AttitudeKalmanFilter(spec("bmi088"), HZ), AttitudeKalmanFilter(spec("bmi088"), HZ)
    err_s, err_p = [], []
    for k in range(0, len(rows), 4):
        for row in rows[k : k + 4]:
            e_s = per_sample.update(ImuSample(row[:3], row[3:], DT))
        e_p = per_period.update_many(rows[k : k + 4], DT)
        if k >= 400:  # after the prior has converged
            err_s.append(e_s.pitch - truth[k + 3, 0])
            err_p.append(e_p.pitch - truth[k + 3, 0])
            assert abs(e_p.pitch - e_s.pitch) < math.radians(0.05)
    rms_s, rms_p = float(np.sqrt(np.mean(np.square(err_s)))), float(np.sqrt(np.mean(np.square(err_p))))
    assert rms_p < 1.1 * rms_s + math.radians(0.005)
    # The covariance agrees too: averaging the readings divides their noise variance by their number.
    np.testing.assert_allclose(per_period.P[:2, :2], per_sample.P[:2, :2], rtol=0.05)


def test_a_period_filter_leaves_a_gyro_spike_out_and_counts_its_interval_as_a_gap() -> None:
    rows, _ = _tilting_imu(80, seed=4)
    clean, spiked = AttitudeKalmanFilter(spec("bmi088"), HZ), AttitudeKalmanFilter(spec("bmi088"), HZ)
    for k in range(0, 76, 4):
        clean.update_many(rows[k : k + 4], DT)
        spiked.update_many(rows[k : k + 4], DT)
    period = rows[76:80].copy()
    period[1, 1] += math.radians(400.0)  # one reading far above the 250 deg/s limit
    a, b = clean.update_many(rows[76:80], DT), spiked.update_many(period, DT)
    assert spiked.gaps == 1 and clean.gaps == 0
    # Integrated, the spike would tilt the estimate by 400 deg/s x 5 ms = 2 deg; left out, only the chassis'
    # own motion over its 5 ms (0.5 rad/s at most: 0.14 deg) goes unseen, and the grown covariance re-levels.
    assert abs(b.pitch - a.pitch) < math.radians(0.15)
    assert spiked.P[0, 0] > clean.P[0, 0]


def test_update_many_falls_back_to_update_row_by_row() -> None:
    class Recorder:
        name = "recorder"

        def __init__(self) -> None:
            self.seen: list[tuple[float, float]] = []

        def reset(self, *, seed: int | None = None) -> None:
            self.seen.clear()

        def update(self, sample: ImuSample) -> Estimate:
            self.seen.append((float(sample.accel[0]), sample.dt))
            return Estimate(float(sample.gyro[0]), 0.0, 0.0, 0.0)

    rec = Recorder()
    rows = np.arange(18, dtype=float).reshape(3, 6)
    est = update_many(rec, rows, DT)
    assert rec.seen == [(3.0, DT), (9.0, DT), (15.0, DT)]
    assert est.pitch == 12.0  # the last row's


def test_a_control_period_costs_one_filterpy_predict_and_at_most_one_update(monkeypatch: pytest.MonkeyPatch) -> None:
    # What keeps the closed loop near the physics' speed (benchmarks/sim_speed.py): two filterpy calls per
    # control period, not two per IMU sample.
    from suspension.estimation import kalman

    calls = {"predict": 0, "update": 0}
    for name in calls:
        fn = getattr(kalman, name)

        def counted(*args: object, _fn: object = fn, _name: str = name) -> object:
            calls[_name] += 1
            return _fn(*args)  # type: ignore[operator]

        monkeypatch.setattr(kalman, name, counted)
    rows, _ = _tilting_imu(400, seed=5)
    kf = AttitudeKalmanFilter(spec("bmi088"), HZ)
    for k in range(0, 400, 4):
        kf.update_many(rows[k : k + 4], DT)
    assert calls == {"predict": 99, "update": 100}  # no prediction before the first period's correction
