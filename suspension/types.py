"""Types shared by every layer of the package (defined once, imported everywhere), and one array helper."""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
"""A float64 numpy array: states, traces, link angles."""

_A = TypeVar("_A", bound=NDArray[Any])


def clip_in_place(a: _A, lo: float, hi: float) -> _A:
    """``a`` clipped to ``[lo, hi]`` in place and returned: ``np.clip``'s values (NaN kept).

    Maximum then minimum with ``out=``, for short arrays on a hot path (an env or control step), where
    ``np.clip``'s dispatch costs more than the work. ``a`` must be the caller's own array.
    """
    return np.minimum(np.maximum(a, lo, out=a), hi, out=a)
