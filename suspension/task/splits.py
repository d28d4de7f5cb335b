"""The project's one split of episode seeds: training, validation, test.

An episode seed fixes a world (:meth:`suspension.task.protocol.Protocol.world`) and
the noise realisations, so the split of seeds is the split of worlds:

* **test** ``[0, 1000)``: every reported number (the regression baselines, README's
  tables, ``suspension-eval`` defaults). No gain, weight, checkpoint or
  hyperparameter is ever chosen on them.
* **train** ``[1000, 10000)``: what tuning (``python -m suspension.training.tuning``)
  and reinforcement learning (each reset draws its world seed here) learn from.
* **validation** ``[10000, 20000)``: checkpoint selection and early stopping of
  learned policies only; nothing is fitted to them.

The ranges are half-open and disjoint; :func:`check` refuses a seed outside the
range its use allows, naming the seed and the range.
"""

from __future__ import annotations

from dataclasses import dataclass

from suspension.settings import SettingsError


@dataclass(frozen=True)
class SeedRange:
    """A half-open range of episode seeds with the use it is reserved for."""

    name: str
    """``train``, ``validation`` or ``test``."""
    low: int
    """First seed of the range."""
    high: int
    """One past the last seed of the range."""

    def __post_init__(self) -> None:
        if not 0 <= self.low < self.high:
            raise SettingsError(f"seed range {self.name}: need 0 <= low < high, got [{self.low}, {self.high})")

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and not isinstance(seed, bool) and self.low <= seed < self.high

    def text(self) -> str:
        """``train seeds 1000-9999``."""
        return f"{self.name} seeds {self.low}-{self.high - 1}"


TEST = SeedRange("test", 0, 1000)
"""Seeds behind reported numbers."""
TRAIN = SeedRange("train", 1000, 10_000)
"""Seeds that tuning and learning may fit."""
VALIDATION = SeedRange("validation", 10_000, 20_000)
"""Seeds for checkpoint selection and early stopping."""
SPLITS = {r.name: r for r in (TRAIN, VALIDATION, TEST)}
"""The three ranges by name."""


def check(seeds: int | list[int] | tuple[int, ...] | range, split: SeedRange, what: str = "seed") -> None:
    """Raise :class:`SettingsError` unless every seed lies in ``split``.

    Args:
        seeds: One seed or several.
        split: The range they must lie in.
        what: How the message names them (``--train-seeds``).
    """
    for s in [seeds] if isinstance(seeds, int) else list(seeds):
        if s not in split:
            raise SettingsError(f"{what} {s} is outside the {split.text()} (seeds are split train/validation/test)")


def describe() -> str:
    """One line stating the split, for README, captions and every run's ``config.json``."""
    return "; ".join(r.text() for r in (TRAIN, VALIDATION, TEST))
