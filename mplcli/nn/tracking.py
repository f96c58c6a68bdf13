"""Per-epoch bookkeeping shared by all trainers: history, stop tests, early stopping."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError
from mplcli.nn.network import Architecture, forward
from mplcli.nn.options import EpochInfo, TrainOptions

FloatArray = NDArray[np.float64]
Callback = Callable[[EpochInfo], bool | None]


class StopTraining(Exception):
    """Raised inside a scipy solver's callback to stop it; ``reason`` is the stop reason."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def split_indices(
    n_samples: int, val_fraction: float, rng: np.random.Generator
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Seeded random split of ``range(n_samples)`` into sorted training and validation rows.

    ``round(val_fraction * n_samples)`` rows (at least one when ``val_fraction > 0``) go to
    validation; at least one row must remain for training.
    """
    if val_fraction <= 0.0:
        return np.arange(n_samples), np.arange(0)
    n_val = max(1, int(round(val_fraction * n_samples)))
    if n_val >= n_samples:
        raise MplcliError(
            f"validation split: {n_samples} samples leave none for training with "
            f"val_fraction={val_fraction}"
        )
    order = rng.permutation(n_samples)
    return np.sort(order[n_val:]), np.sort(order[:n_val])


class EpochTracker:
    """Records each epoch and decides when to stop.

    A trainer calls :meth:`observe` once per epoch (epoch 0 is the starting point) with the
    current parameters and training performance; a returned string is the stop reason.
    """

    def __init__(
        self,
        arch: Architecture,
        opts: TrainOptions,
        xn_val: FloatArray,
        tn_val: FloatArray,
        callback: Callback | None = None,
    ) -> None:
        self.arch = arch
        self.opts = opts
        self.perf = opts.performance_function()
        self.xn_val = xn_val
        self.tn_val = tn_val
        self.callback = callback
        self.train_perf: list[float] = []
        self.val_perf: list[float] = []
        self.best_epoch = 0
        self.best_params: FloatArray | None = None
        self.last_params: FloatArray | None = None
        self._best_val = np.inf
        self._fails = 0

    @property
    def has_validation(self) -> bool:
        """True when a validation split is in use."""
        return self.xn_val.shape[0] > 0

    @property
    def epoch(self) -> int:
        """Index of the last epoch observed."""
        return len(self.train_perf) - 1

    def observe(
        self, params: FloatArray, train_perf: float, grad_norm: float | None = None
    ) -> str | None:
        """Record one epoch; return why training must stop now, or None."""
        epoch = len(self.train_perf)
        # An epoch that left the weights unchanged (a swarm whose best did not move) is not
        # a validation failure: nothing was learned, nothing was over-fitted.
        moved = self.last_params is None or not np.array_equal(params, self.last_params)
        self.train_perf.append(float(train_perf))
        self.last_params = np.array(params)
        val = None
        if self.has_validation:
            e = forward(self.arch, params, self.xn_val) - self.tn_val
            val = self.perf.value(e, params)
            self.val_perf.append(val)
            if val < self._best_val:
                self._best_val, self._fails = val, 0
                self.best_epoch, self.best_params = epoch, np.array(params)
            elif moved:
                self._fails += 1
        else:
            self.best_epoch, self.best_params = epoch, np.array(params)
        stop = self.callback is not None and bool(
            self.callback(
                EpochInfo(self.opts.trainer, epoch, self.opts.epochs, float(train_perf), val)
            )
        )
        if train_perf <= self.opts.goal:
            return "goal"
        if epoch >= self.opts.epochs:
            return "max_epochs"
        if grad_norm is not None and grad_norm < self.opts.min_grad:
            return "min_grad"
        if self._fails >= self.opts.max_fail:
            return "max_fail"
        return "callback" if stop else None
