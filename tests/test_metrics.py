"""Metrics on a hand-made trace with known answers."""

import math

import numpy as np
import pytest

from suspension.evaluation.metrics import METRICS, TRACE_COLUMNS, aggregate, episode_metrics


def make_trace(n=101, dt=0.02):
    t = np.arange(1, n + 1) * dt
    tr = {c: np.zeros(n) for c in TRACE_COLUMNS}
    tr["t"] = t
    tr["speed"] = np.full(n, 0.7)
    tr["closure_violation"] = np.full(n, 1e-4)
    tr["ctrl_time"] = np.full(n, 1e-5)
    return tr


def test_known_answers():
    tr = make_trace()
    n = len(tr["t"])
    # The front axle reaches the face (x = 5, minus one wheel radius) at index 40; crossing at index 80.
    tr["front_axle_x"] = np.linspace(4.0, 6.0, n)
    start = int(np.flatnonzero(tr["front_axle_x"] >= 5.0 - 0.15)[0])
    tr["pitch_true"][start:81] = math.radians(10.0)  # a flat 10 deg plateau over the window
    tr["pitch_true"][90] = math.radians(-12.0)  # the peak, after the window
    tr["speed"][50:55] = -0.1  # 5 samples backwards: 0.1 s of rebound
    tr["torque_fl"][:] = 2.0
    tr["rate_fl"][:] = 0.5  # 1 W for the whole episode
    tr["pitch_est"] = tr["pitch_true"] + math.radians(1.0)  # constant 1 deg estimator error
    m = episode_metrics(tr, face_x=5.0, cross_index=80, outcome="crossed")
    assert m["success"] and m["crossed"] and not m["flipped"]
    assert m["peak_pitch_deg"] == pytest.approx(12.0)
    assert m["rms_pitch_deg"] == pytest.approx(10.0)
    assert m["time_backwards_s"] == pytest.approx(0.1)
    assert m["time_to_cross_s"] == pytest.approx(tr["t"][80])
    assert m["speed_min_ms"] == pytest.approx(-0.1)
    assert m["link_energy_j"] == pytest.approx(1.0 * 0.02 * n)
    assert m["peak_link_torque_nm"] == pytest.approx(2.0)
    assert not m["exceeded_20deg"]
    assert m["est_pitch_rms_err_deg"] == pytest.approx(1.0)
    assert m["max_closure_violation_mm"] == pytest.approx(0.1)
    assert m["ctrl_time_median_us"] == pytest.approx(10.0)
    assert set(m) == set(METRICS)


def test_not_crossed_and_limit():
    tr = make_trace()
    tr["front_axle_x"][:] = 0.0
    tr["pitch_true"][10] = math.radians(25.0)
    m = episode_metrics(tr, face_x=5.0, cross_index=None, outcome="timeout")
    assert not m["success"] and not m["crossed"]
    assert math.isnan(m["time_to_cross_s"])
    assert m["exceeded_20deg"]


def test_aggregate():
    a = {k: 0.0 for k in METRICS}
    b = {k: 1.0 for k in METRICS}
    b["time_to_cross_s"] = math.nan
    s = aggregate([a, b])
    assert s["peak_pitch_deg"] == {"mean": 0.5, "min": 0.0, "max": 1.0}
    assert s["time_to_cross_s"]["mean"] == 0.0  # NaN episodes are left out
