"""Array types used in annotations across the package."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: A float64 array of any shape (the shape is stated in each docstring).
FloatArray = NDArray[np.float64]
#: A boolean array of any shape.
BoolArray = NDArray[np.bool_]
