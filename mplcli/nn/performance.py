"""Performance (loss) functions, as MATLAB's ``mse``, ``sse`` and ``msereg``.

All take the errors ``e = output - target`` (shape ``(n_samples, n_outputs)``, normalized
units) and the flat parameter vector ``w``:

- ``mse``:    mean(e**2) over all ``n_samples * n_outputs`` elements;
- ``sse``:    sum(e**2);
- ``msereg``: ``ratio * mse + (1 - ratio) * msw`` with ``msw = mean(w**2)``, which pulls the
  weights toward zero and so smooths the fitted function (MATLAB's default ratio is 0.9).

Each is also a sum of squared residuals ``r = [c_e * e.ravel(), c_w * w]``, which is what
Levenberg-Marquardt minimizes (:meth:`Performance.residual_scales`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError

FloatArray = NDArray[np.float64]

PERFORMANCE_NAMES = ("mse", "sse", "msereg")


@dataclass(frozen=True)
class Performance:
    """A performance function: ``name`` in ``mse``, ``sse``, ``msereg``; ``ratio`` for msereg."""

    name: str = "mse"
    ratio: float = 0.9

    def __post_init__(self) -> None:
        if self.name not in PERFORMANCE_NAMES:
            raise MplcliError(
                f"unknown performance function {self.name!r}: expected one of "
                + ", ".join(PERFORMANCE_NAMES)
            )
        if not 0.0 < float(self.ratio) <= 1.0:
            raise MplcliError(f"msereg ratio must be in (0, 1], got {self.ratio}")

    def residual_scales(self, n_errors: int, n_params: int) -> tuple[float, float]:
        """``(c_e, c_w)`` such that the performance is ``sum((c_e e)**2) + sum((c_w w)**2)``."""
        if self.name == "sse":
            return 1.0, 0.0
        if self.name == "mse":
            return 1.0 / np.sqrt(n_errors), 0.0
        return float(np.sqrt(self.ratio / n_errors)), float(np.sqrt((1.0 - self.ratio) / n_params))

    def value(self, e: FloatArray, w: FloatArray) -> float:
        """Performance of errors ``e`` with parameters ``w``."""
        c_e, c_w = self.residual_scales(e.size, w.size)
        total = c_e * c_e * float(np.sum(e * e))
        if c_w:
            total += c_w * c_w * float(np.sum(w * w))
        return total

    def values(self, e: FloatArray, w: FloatArray) -> FloatArray:
        """Vectorized :meth:`value` for stacks: ``e`` (m, n, k) and ``w`` (m, n_params)."""
        c_e, c_w = self.residual_scales(e[0].size, w.shape[1])
        total = c_e * c_e * np.sum(e * e, axis=(1, 2))
        if c_w:
            total = total + c_w * c_w * np.sum(w * w, axis=1)
        return np.asarray(total)

    def grad_errors(self, e: FloatArray, n_params: int) -> FloatArray:
        """Partial derivative of the performance with respect to each error."""
        c_e, _ = self.residual_scales(e.size, n_params)
        return 2.0 * c_e * c_e * e

    def grad_params(self, w: FloatArray, n_errors: int) -> FloatArray:
        """Direct partial derivative with respect to the parameters (msereg's weight term)."""
        _, c_w = self.residual_scales(n_errors, w.size)
        return 2.0 * c_w * c_w * w
