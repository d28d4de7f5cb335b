"""The perfect-state baseline: ground truth passed through (for analysis only)."""

from __future__ import annotations

from collections.abc import Callable

from suspension.estimation.base import Array, Estimate, ImuSample, imu_rows


class TruthEstimator:
    """Returns the simulator's true attitude; it ignores the IMU.

    Use it to measure what a perfect estimate would be worth. It reads the
    plant, so it is never a controller's default.
    """

    name = "truth"

    def __init__(self, source: Callable[[], Estimate]) -> None:
        """Args: source: returns the true attitude when called."""
        self._source = source

    def reset(self, *, seed: int | None = None) -> None:
        """Nothing to reset."""

    def update(self, sample: ImuSample) -> Estimate:
        """The true attitude now."""
        del sample
        return self._source()

    def update_many(self, samples: Array, dt: float) -> Estimate:
        """The true attitude now (the samples are only checked)."""
        del dt
        imu_rows(samples)
        return self._source()
