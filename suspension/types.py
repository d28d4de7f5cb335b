"""Types shared by every layer of the package (defined once, imported everywhere)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
"""A float64 numpy array: states, traces, link angles."""
