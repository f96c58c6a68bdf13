"""What one PSO run returns, and what each epoch's callback sees."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mplcli.pso.options import PSOOptions

#: stop_reason -> the line printed after the run (the toolbox's wording where it had one).
STOP_MESSAGES: dict[str, str] = {
    "goal": "--> Error Goal reached, successful termination!",
    "stagnation": "--> Solution likely, GBest hasn't changed by at least {tol:g} for {n} epochs.",
    "max_epochs": "--> Maximum number of epochs ({epochs}) reached.",
    "callback": "--> Stopped by the callback after {epochs} epochs.",
}


@dataclass(frozen=True)
class EpochProgress:
    """Passed to the per-epoch callback after each epoch's update.

    Attributes
    ----------
    epoch
        The epoch just finished (1-based).
    max_epochs
        The run's epoch limit.
    best_value
        Global best value (the cost's own value, whatever the mode).
    best_position
        A copy of the global best position, shape ``(dims,)``.
    tracker_reset
        True if the tracker detected a changed environment this epoch.
    """

    epoch: int
    max_epochs: int
    best_value: float
    best_position: NDArray[np.float64]
    tracker_reset: bool


@dataclass(frozen=True)
class PSOResult:
    """The outcome of one PSO run.

    Attributes
    ----------
    best_position
        Global best position, shape ``(dims,)``.
    best_value
        The cost at ``best_position`` (the cost's own value, also in ``max`` and ``target``
        modes).
    epochs
        Epochs run (0 if the initial swarm already met the goal).
    evaluations
        Cost evaluations used (rows passed to the cost, initial swarm included).
    stop_reason
        ``"goal"``, ``"stagnation"``, ``"max_epochs"`` or ``"callback"``.
    history
        Global best value after each epoch, shape ``(epochs + 1,)``; index 0 is the
        initial swarm.
    best_position_history
        Global best position after each epoch, shape ``(epochs + 1, dims)``.
    final_positions
        Swarm positions at the end, shape ``(particles, dims)``.
    positions
        Every epoch's swarm positions, shape ``(epochs + 1, particles, dims)``, when
        ``options.record_positions`` was set; else None.
    tracker_resets
        Epochs at which the tracker detected a changed environment.
    options
        The options of the run.
    """

    best_position: NDArray[np.float64]
    best_value: float
    epochs: int
    evaluations: int
    stop_reason: str
    history: NDArray[np.float64]
    best_position_history: NDArray[np.float64]
    final_positions: NDArray[np.float64]
    positions: NDArray[np.float64] | None
    tracker_resets: tuple[int, ...]
    options: PSOOptions

    @property
    def message(self) -> str:
        """The stop-reason line, as the toolbox printed it."""
        return STOP_MESSAGES[self.stop_reason].format(
            tol=self.options.stall_tol, n=self.options.stall_epochs, epochs=self.epochs
        )
