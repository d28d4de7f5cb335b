"""The policy-input encoders of :mod:`suspension.task.observation`."""

import math

import numpy as np
import pytest

from suspension.task.observation import OBS_BOUND, Observation, observation_vector


@pytest.mark.parametrize(
    ("pitch", "roll", "distance", "height"),
    [(0.1, -0.2, 3.0, 0.32), (2.0, -3.0, 60.0, 0.8), (math.nan, -0.0, -70.0, -1.0), (0.0, 0.0, 50.0, 0.5)],
)
def test_paper_vector_is_the_clipped_float32_reading(pitch: float, roll: float, distance: float, height: float) -> None:
    obs = Observation(
        t=0.0, pitch=pitch, roll=roll, pitch_rate=0.0, roll_rate=0.0, distance=distance, obstacle_height=height
    )
    want = np.clip(
        np.array([math.degrees(pitch), math.degrees(roll), distance, 100.0 * height], dtype=np.float32),
        -OBS_BOUND,
        OBS_BOUND,
    )
    got = observation_vector(obs)
    assert got.dtype == np.float32 and got.tobytes() == want.tobytes()  # NaN kept, signs of zero kept
    assert float(np.nanmax(np.abs(got))) <= OBS_BOUND
