"""Moving test functions (the seed's tracking problems), driven by the epoch count.

Each is an object with ``__call__(X)`` and ``set_epoch(k)``; :func:`mplcli.pso.optimize`
calls ``set_epoch`` before every evaluation, so a run is repeatable (the toolbox's versions
moved with the wall clock). ``optimum(epoch)`` gives where the global minimum is at an epoch.

- :func:`f6_linear`: Schaffer f6 whose centre moves along a straight line.
- :func:`f6_spiral`: f6 whose centre moves out from the origin on a Fermat spiral
  ``r = a sqrt(theta)``.
- :func:`f6_bubbles`: two f6 "bubbles" whose depths are modulated out of phase, so the
  global minimum switches between them; with ``circling=True`` the two bubbles also circle
  each other about the origin.
- :class:`MovingF6` with any centre path (e.g. one that jumps, for tests).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Path = Callable[[int], Array]


def _f6(x: Array, centre: Array) -> Array:
    diff = x - centre
    r2 = np.einsum("ij,ij->i", diff, diff)
    return 0.5 + (np.sin(np.sqrt(r2)) ** 2 - 0.5) / (1.0 + 0.001 * r2) ** 2


class MovingF6:
    """Schaffer f6 centred on ``centre(epoch)``; minimum 0 there.

    Parameters
    ----------
    centre
        Maps the epoch (0, 1, 2, ...) to the centre, an array of shape ``(dims,)``.
    """

    def __init__(self, centre: Path) -> None:
        self._path = centre
        self.epoch = 0
        self._centre = np.asarray(centre(0), dtype=float)

    def set_epoch(self, epoch: int) -> None:
        """Move the function to epoch ``epoch``."""
        self.epoch = epoch
        self._centre = np.asarray(self._path(epoch), dtype=float)

    def optimum(self, epoch: int | None = None) -> Array:
        """Position of the minimum at ``epoch`` (default: the current one)."""
        return np.asarray(self._path(self.epoch if epoch is None else epoch), dtype=float)

    def __call__(self, x: Array) -> Array:
        return _f6(x, self._centre)


class BubblesF6:
    """Two f6 wells with depths modulated out of phase.

    ``f(x) = min_i [1 - a_i(k) (1 - f6(x - c_i(k)))]`` with ``a_1 = m + h sin(2 pi k / T)``,
    ``a_2 = m - h sin(2 pi k / T)``: each well bottoms out at ``1 - a_i``, so the global
    minimum sits at the centre of whichever bubble is deeper and is ``1 - max(a_i)``.

    Parameters
    ----------
    centres
        Maps the epoch to the two centres, an array of shape ``(2, dims)``.
    period_epochs
        Period ``T`` of the amplitude modulation.
    mean, swing
        ``m`` and ``h`` of the amplitudes (``0 < m - h``, ``m + h <= 1``).
    """

    def __init__(
        self, centres: Path, period_epochs: float = 400.0, mean: float = 0.75, swing: float = 0.25
    ) -> None:
        self._path = centres
        self.period_epochs = period_epochs
        self.mean, self.swing = mean, swing
        self.epoch = 0
        self.set_epoch(0)

    def amplitudes(self, epoch: int) -> tuple[float, float]:
        """``(a_1, a_2)`` at ``epoch``."""
        s = self.swing * math.sin(2.0 * math.pi * epoch / self.period_epochs)
        return self.mean + s, self.mean - s

    def set_epoch(self, epoch: int) -> None:
        """Move the function to epoch ``epoch``."""
        self.epoch = epoch
        self._centres = np.asarray(self._path(epoch), dtype=float)
        self._amps = self.amplitudes(epoch)

    def optimum(self, epoch: int | None = None) -> Array:
        """Centre of the deeper bubble at ``epoch`` (default: the current one)."""
        k = self.epoch if epoch is None else epoch
        a1, a2 = self.amplitudes(k)
        return np.asarray(self._path(k), dtype=float)[0 if a1 >= a2 else 1]

    def minimum(self, epoch: int | None = None) -> float:
        """Global minimum value at ``epoch``."""
        return 1.0 - max(self.amplitudes(self.epoch if epoch is None else epoch))

    def __call__(self, x: Array) -> Array:
        (a1, a2), c = self._amps, self._centres
        w1 = 1.0 - a1 * (1.0 - _f6(x, c[0]))
        w2 = 1.0 - a2 * (1.0 - _f6(x, c[1]))
        return np.minimum(w1, w2)


def f6_linear(
    start: tuple[float, float] = (-20.0, -20.0), step_per_epoch: tuple[float, float] = (0.02, 0.02)
) -> MovingF6:
    """f6 moving in a straight line: centre ``start + k * step_per_epoch``."""
    s, v = np.asarray(start, dtype=float), np.asarray(step_per_epoch, dtype=float)
    return MovingF6(lambda k: s + k * v)


def f6_spiral(scale: float = 5.0, rad_per_epoch: float = 0.01) -> MovingF6:
    """f6 moving out on a Fermat spiral: ``theta = k rad_per_epoch``, ``r = scale sqrt(theta)``."""

    def centre(k: int) -> Array:
        theta = k * rad_per_epoch
        r = scale * math.sqrt(theta)
        return np.array([r * math.cos(theta), r * math.sin(theta)])

    return MovingF6(centre)


def f6_bubbles(
    separation: float = 50.0,
    period_epochs: float = 400.0,
    circling: bool = False,
    epochs_per_turn: float = 1000.0,
) -> BubblesF6:
    """Two f6 bubbles ``separation`` apart, amplitude-modulated out of phase.

    With ``circling=True`` they also turn about the origin once every ``epochs_per_turn``.
    """
    half = separation / 2.0

    def centres(k: int) -> Array:
        angle = 2.0 * math.pi * k / epochs_per_turn if circling else 0.0
        c = np.array([half * math.cos(angle), half * math.sin(angle)])
        return np.stack([c, -c])

    return BubblesF6(centres, period_epochs)
