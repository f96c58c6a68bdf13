"""Normalization of network inputs and outputs to [-1, 1], as MATLAB's ``mapminmax``.

Each column (feature) ``x`` of a data matrix (rows are samples) is mapped linearly so that
its minimum goes to -1 and its maximum to +1::

    y = (x - x_min) * gain - 1,    gain = 2 / (x_max - x_min)

A constant column (``x_max == x_min``) has no range to stretch: it gets ``gain = 1`` and is
mapped to 0 (MATLAB maps it to -1), so a constant input adds nothing to any net input and a
constant target is the network's easiest output. No division by zero occurs either way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError

FloatArray = NDArray[np.float64]


def _readonly(values: Any) -> FloatArray:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class MinMaxMap:
    """A fitted ``mapminmax`` setting for data with ``len(x_min)`` columns.

    Attributes
    ----------
    x_min, x_max : ndarray, shape (n_features,)
        Column minima and maxima of the data it was fitted to.
    """

    x_min: FloatArray
    x_max: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_min", _readonly(self.x_min))
        object.__setattr__(self, "x_max", _readonly(self.x_max))
        if self.x_min.ndim != 1 or self.x_min.shape != self.x_max.shape:
            raise MplcliError(
                "normalization: x_min and x_max must be 1-D of equal length, got shapes "
                f"{self.x_min.shape} and {self.x_max.shape}"
            )
        if not (np.all(np.isfinite(self.x_min)) and np.all(np.isfinite(self.x_max))):
            raise MplcliError("normalization: x_min and x_max must be finite")
        if np.any(self.x_max < self.x_min):
            raise MplcliError("normalization: x_max must be >= x_min in every column")

    @property
    def n_features(self) -> int:
        """Number of columns this map normalizes."""
        return int(self.x_min.shape[0])

    @property
    def constant(self) -> NDArray[np.bool_]:
        """True for columns whose fitted data was constant."""
        return np.asarray(self.x_max == self.x_min)

    @property
    def gain(self) -> FloatArray:
        """Per-column scale factor ``2 / (x_max - x_min)`` (1 for constant columns)."""
        span = self.x_max - self.x_min
        safe = np.where(self.constant, 1.0, span)
        return np.where(self.constant, 1.0, 2.0 / safe)

    @property
    def offset(self) -> FloatArray:
        """Normalized value of ``x_min``: -1, or 0 for constant columns."""
        return np.where(self.constant, 0.0, -1.0)

    def apply(self, x: FloatArray) -> FloatArray:
        """Map data ``x`` (shape ``(n_samples, n_features)``) to normalized units."""
        x = self._check(x, "apply")
        return (x - self.x_min) * self.gain + self.offset

    def reverse(self, y: FloatArray) -> FloatArray:
        """Map normalized data back to original units (the inverse of :meth:`apply`)."""
        y = self._check(y, "reverse")
        return (y - self.offset) / self.gain + self.x_min

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready form (floats round-trip exactly through JSON)."""
        return {"x_min": [float(v) for v in self.x_min], "x_max": [float(v) for v in self.x_max]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MinMaxMap:
        """Rebuild a map written by :meth:`to_dict`."""
        try:
            return cls(np.asarray(data["x_min"], float), np.asarray(data["x_max"], float))
        except (KeyError, TypeError, ValueError) as exc:
            raise MplcliError(f"normalization: expected x_min and x_max lists ({exc})") from None

    def _check(self, x: FloatArray, what: str) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise MplcliError(
                f"normalization {what}: expected an array of shape (n_samples, "
                f"{self.n_features}), got {x.shape}"
            )
        return x


def fit_minmax(x: FloatArray) -> MinMaxMap:
    """Fit a :class:`MinMaxMap` to the columns of ``x`` (shape ``(n_samples, n_features)``).

    Raises
    ------
    MplcliError
        If ``x`` is not 2-D with at least one row, or holds NaN or infinity.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise MplcliError(f"normalization: expected a 2-D array with rows, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise MplcliError("normalization: data holds NaN or infinite values")
    return MinMaxMap(x.min(axis=0), x.max(axis=0))
