"""One handoff state's optimization: a PSO swarm whose particles fly as one engine batch.

:func:`solve_state` is the unit of work a campaign hands to its workers. It takes a
picklable :class:`StateTask`, compiles the state's MPL program once
(:func:`mplcli.mission.program.mpl_program`) and runs the PSO with a cost that applies each
particle's 25 controls to it (:func:`mplcli.mission.program.apply_controls`) and flies the
whole swarm with :func:`mplcli.engine.run_kernel`. The best particle is then rendered to
deck text, parsed and flown again from that text alone, so the reported numbers are exactly
what ``mplcli run`` prints for the written deck.

Every particle's cost reads the engine's per-step extrema (limits broken between two
records count; see :mod:`mplcli.mission.cost`), and the results row carries the best
flight's (:data:`LIMIT_COLUMNS`), so a report can say which limits bound.

Over a ``[flight] terrain`` the decks land on it (:func:`flight_target`: the target at the
ground's height there) and the cost reads the heights above a grid terrain's ground
(``hagl``; :func:`mplcli.mission.cost.evaluate`); the results' ``altitude_miss_m`` is then
the touchdown's ``hagl``.

The PSO's random stream comes only from the task's seed, so a state's result does not
depend on which worker ran it or in what order.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mplcli.campaign.config import CampaignConfig
from mplcli.campaign.polish import polish
from mplcli.deck import parse_text
from mplcli.engine import FlightProgram, compile_deck, fly, run_kernel
from mplcli.engine import layout as L
from mplcli.mission.controls import NAMES, render_state_text
from mplcli.mission.cost import TERMS, CostBreakdown, evaluate, local_offsets_m
from mplcli.mission.program import apply_controls, landing_target, mpl_program, over_grid
from mplcli.pipeline import columns
from mplcli.pso import EpochProgress, optimize

Array = NDArray[np.float64]

#: Outputs the cost reads from each trajectory.
COST_COLUMNS: tuple[str, ...] = (
    "time", "event", "gdalt", "gdlat", "long", "ur", "vr", "wr", "wprop", "thrust", "eta",
    "bnkang", "hagl",
)  # fmt: skip
_COL = {name: L.OUTPUT_NAMES.index(name) for name in COST_COLUMNS}
_UR, _VR, _WR = (L.OUTPUT_NAMES.index(name) for name in ("ur", "vr", "wr"))
#: Initial-state columns carried into the results table (as ``initial_*``) when present.
STATE_COLUMNS: tuple[str, ...] = columns.HANDOFF


@dataclass(frozen=True)
class StateTask:
    """Everything one state's run needs (picklable, sent to a worker)."""

    state_id: int
    source_index: int
    state: Mapping[str, float]
    seed_entropy: int
    config: CampaignConfig
    seed_positions: tuple[tuple[float, ...], ...] | None = None  # first particles (warm start)

    def seed_sequence(self) -> np.random.SeedSequence:
        """The state's stream: ``SeedSequence(seed, spawn_key=(state_id,))``."""
        return np.random.SeedSequence(self.seed_entropy, spawn_key=(self.state_id,))


@dataclass(frozen=True)
class StateOutcome:
    """What a finished state leaves behind: one results row, its best trajectory and
    convergence history, and the best deck's text."""

    state_id: int
    row: dict[str, object]
    trajectory: pd.DataFrame
    convergence: pd.DataFrame
    deck_text: str


class SwarmCost:
    """The PSO cost of one state: fly the rows of ``X`` as a batch, return their costs.

    Remembers the best breakdown seen and, after each call (one epoch), the best cost,
    miss distance and touchdown speed so far.
    """

    def __init__(self, program: FlightProgram, config: CampaignConfig) -> None:
        self.program = program
        self.config = config
        #: the point the flights aim at (over a terrain its altitude is the ground's there)
        #: and whether the cost reads the heights above a grid terrain (:func:`over_grid`)
        self.target = flight_target(config)
        self.on_terrain = over_grid(config.flight.terrain)
        self.best: CostBreakdown | None = None
        self.history: list[tuple[float, float, float, int]] = []
        self.evaluations = 0
        #: (gdlat, long) where each trajectory of the last :meth:`breakdowns` call ended,
        #: its final outputs and per-step extrema
        self.last_ends: Array = np.empty((0, 2))
        self.last_final: Array = np.empty((0, L.NOUT))
        self.last_extrema: dict[str, Array] = {}

    def breakdowns(self, x: Array) -> list[CostBreakdown]:
        """Fly the rows of ``x`` (shape ``(n, 25)``) and evaluate each trajectory."""
        batch = run_kernel(self.program, apply_controls(self.program, x), record=True)
        status = batch.status_names
        out = []
        ends = batch.records[batch.offsets[1:] - 1]
        self.last_ends = np.column_stack((ends[:, _COL["gdlat"]], ends[:, _COL["long"]]))
        self.last_final = batch.final
        extrema = batch.extrema
        self.last_extrema = extrema
        for i in range(x.shape[0]):
            rows = batch.records[batch.offsets[i] : batch.offsets[i + 1]]
            traj = {name: rows[:, k] for name, k in _COL.items()}
            measured = {name: float(v[i]) for name, v in extrema.items()}
            out.append(evaluate(traj, self.target, self.config.cost, status[i], measured,
                                self.on_terrain))  # fmt: skip
        return out

    def costs(self, x: Array) -> Array:
        """The costs of the rows of ``x``, counted in :attr:`evaluations` and :attr:`best`
        (not in :attr:`history`: that is one entry per epoch)."""
        found = self.breakdowns(np.asarray(x, dtype=float))
        self.evaluations += len(found)
        costs = np.array([b.cost for b in found])
        i = int(np.argmin(costs))
        if self.best is None or costs[i] < self.best.cost:
            self.best = found[i]
        return costs

    def __call__(self, x: Array) -> Array:
        costs = self.costs(x)
        b = self.best
        assert b is not None
        self.history.append((b.cost, b.miss_distance_m, b.touchdown_speed_mps, self.evaluations))
        return costs

    def touchdown(self, x: Array) -> tuple[Array, Array]:
        """:mod:`mplcli.campaign.polish`'s flyer: for the rows of ``x``, the touchdown's
        residuals (north, east, altitude offsets from the target, m; north, east speeds
        and the down speed less ``[polish] descent_mps``, m/s; the parafoil bank beyond
        the limit times ``bank_weight``) and the costs."""
        costs = self.costs(x)
        f, target = self.last_final, self.target
        north, east = local_offsets_m(f[:, L.O_GDLAT], f[:, L.O_LONG], target)
        if self.on_terrain:  # the height above the local ground
            height = f[:, L.O_HAGL]
        else:
            height = f[:, L.O_GDALT] - float(target["altref"])
        settings = self.config.polish
        bank = self.last_extrema["max_bank_lifting_deg"]
        over = np.nan_to_num(bank - self.config.cost.parafoil_bank_limit_deg, nan=0.0)
        residuals = np.column_stack((
            north, east, height,
            f[:, _UR], f[:, _VR], f[:, _WR] - settings.descent_mps,
            settings.bank_weight * np.maximum(over, 0.0),
        ))  # fmt: skip
        return residuals, costs


def flight_target(config: CampaignConfig) -> dict[str, float]:
    """The point a campaign's decks land on and its cost aims at: ``[target]``, over a
    ``[flight] terrain`` at the ground's height there
    (:func:`mplcli.mission.program.landing_target`)."""
    return landing_target(config.target, config.flight.terrain)


def state_program(state: Mapping[str, float], config: CampaignConfig) -> FlightProgram:
    """The compiled MPL program of one state for a campaign: its target, bounds, integrator
    and terrain (:func:`mplcli.mission.program.mpl_program`)."""
    flight = config.flight
    return mpl_program(state, flight_target(config), config.bounds, flight.integrator,
                       flight.terrain)  # fmt: skip


#: Results columns of the limits the best flight came to, measured on every integration
#: step (``mplcli.engine`` extrema -> column; NaN where the phase never occurred).
LIMIT_COLUMNS: dict[str, str] = {
    "max_q_pa": "max_q_pa",
    "max_bank_lifting_deg": "max_parafoil_bank_deg",
    "max_bank_thrusting_deg": "max_thrust_bank_deg",
    "max_tilt_thrusting_deg": "max_thrust_tilt_deg",
    "min_eta_thrusting": "min_throttle_on",
    "max_eta_thrusting": "max_throttle_on",
    "min_gdalt_m": "min_gdalt_m",
    "min_wprop_n": "min_wprop_n",
}


def limit_columns(extrema: Mapping[str, float]) -> dict[str, float]:
    """The results columns :data:`LIMIT_COLUMNS` of one flight's per-step extrema."""
    return {col: float(extrema[name]) for name, col in LIMIT_COLUMNS.items()}


def _breakdown_columns(b: CostBreakdown) -> dict[str, object]:
    row: dict[str, object] = {"cost": b.cost}
    row.update({f"term_{k}": float(v) for k, v in b.terms.items() if k in TERMS})
    row.update({"constraint": b.constraint, "goal": b.goal, "lost": b.lost,
                "out_of_propellant": b.out_of_propellant, "below_surface": b.below_surface,
                "why": b.why})  # fmt: skip
    return row


@dataclass(frozen=True)
class SwarmRun:
    """The outcome of a state's PSO, over all its restarts and polish attempts."""

    best_position: Array
    best_value: float
    epochs: int
    evaluations: int
    stop_reason: str
    restarts: int
    polish_attempts: int = 0
    polish_flights: int = 0
    polished: bool = False  # the best position came from a polish attempt


class _Polisher:
    """The ``[polish]`` attempts of one state: when to try, and the best they found."""

    def __init__(self, cost: SwarmCost, config: CampaignConfig) -> None:
        self.cost, self.settings = cost, config.polish
        self.barrier = config.cost.constraint_cost
        self.goal = 0.0 if config.swarm.goal is None else float(config.swarm.goal)
        self.bounds = config.space.arrays()
        self.attempts, self.flights, self.solved = 0, 0, False
        self.start_value = math.inf
        self.best: Array | None = None
        self.best_value = math.inf

    def __call__(self, progress: EpochProgress) -> bool:
        """Try from the swarm's best when it is feasible and has improved enough since the
        last start; True when an attempt met the goal."""
        value, s = progress.best_value, self.settings
        if (self.attempts >= s.attempts or value >= self.barrier or value <= self.goal
                or value > s.improvement * self.start_value):  # fmt: skip
            return False
        self.attempts += 1
        self.start_value = value
        out = polish(self.cost.touchdown, progress.best_position, *self.bounds, s, self.goal)
        self.flights += out.flights
        if out.value < self.best_value:
            self.best, self.best_value = out.position, out.value
        self.solved = out.solved
        return out.solved


def run_swarm(
    cost: SwarmCost,
    config: CampaignConfig,
    rng: np.random.Generator,
    seed_positions: Array | None = None,
    stop: Callable[[EpochProgress], bool] | None = None,
) -> SwarmRun:
    """Run the state's PSO; with ``restart_stall_epochs`` (> 0), restart stalled swarms.

    ``seed_positions`` (a warm start) replace the first particles of the first swarm.
    ``stop`` (called after every epoch) ends the whole run when it returns True (stop
    reason ``"callback"``, as a callback stop of the PSO).

    A swarm has stalled when its best cost fell by less than ``restart_improvement``
    (relative) over the last ``restart_stall_epochs`` epochs. A restart draws a fresh swarm
    from the same generator, with the best position so far as its first particle (unless
    ``restart_keep_best`` is off: an independent swarm), and runs for the epochs left, at
    ``restart_velocity_fraction`` when that is set.
    The run ends at the goal or when ``epochs`` epochs are used.
    """
    swarm = config.swarm
    base = config.pso_options()
    polisher = (_Polisher(cost, config) if config.polish.enabled and isinstance(cost, SwarmCost)
                else None)  # fmt: skip
    if polisher is not None:
        stop = _then(stop, polisher)
    if not swarm.restart_stall_epochs:  # None or 0: one run
        r = optimize(cost, base, rng=rng, seed_positions=seed_positions, callback=stop)
        return _finish(r.best_position, r.best_value, r.epochs, r.evaluations, r.stop_reason, 0,
                       polisher)  # fmt: skip
    window, keep = swarm.restart_stall_epochs, 1.0 - swarm.restart_improvement
    left, used, evaluations, restarts = swarm.epochs, 0, 0, 0
    best: Array | None = None
    best_value = float("inf")
    reason = "max_epochs"
    stopped: list[bool] = []
    while left > 0:
        history: list[float] = []

        def stalled(progress: EpochProgress, history: list[float] = history) -> bool:
            if stop is not None and stop(progress):
                stopped.append(True)
                return True
            history.append(progress.best_value)
            k = len(history)
            return k > window and history[-1] > keep * history[k - 1 - window]

        opts = replace(base, max_epochs=left, stall_epochs=None)
        if best is not None and swarm.restart_velocity_fraction is not None:
            lower, upper = config.space.arrays()
            opts = replace(opts, max_velocity=tuple(swarm.restart_velocity_fraction
                                                    * (upper - lower)))  # fmt: skip
        seeds = seed_positions if best is None else best[None, :]
        if best is not None and not swarm.restart_keep_best:
            seeds = None
        r = optimize(cost, opts, rng=rng, seed_positions=seeds, callback=stalled)
        used += r.epochs
        evaluations += r.evaluations
        left -= max(r.epochs, 1)
        if r.best_value <= best_value:
            best, best_value = r.best_position, r.best_value
        reason = r.stop_reason
        if reason == "goal" or stopped:
            break
        restarts += reason == "callback" and left > 0
    assert best is not None
    return _finish(best, best_value, used, evaluations, reason, restarts, polisher)


def _then(stop: Callable[[EpochProgress], bool] | None, polisher: _Polisher
          ) -> Callable[[EpochProgress], bool]:  # fmt: skip
    """The epoch callback ``stop``, then (unless it stopped the run) a polish attempt."""
    return lambda progress: (stop is not None and stop(progress)) or polisher(progress)


def _finish(best: Array, value: float, epochs: int, evaluations: int, reason: str, restarts: int,
            polisher: _Polisher | None) -> SwarmRun:  # fmt: skip
    """The run's outcome, with the polish attempts' best when it beats the swarms'."""
    if polisher is None:
        return SwarmRun(best, value, epochs, evaluations, reason, restarts)
    polished = polisher.best is not None and polisher.best_value < value
    if polished:
        assert polisher.best is not None
        best, value = polisher.best, polisher.best_value
    if polisher.solved:
        reason = "goal"
    return SwarmRun(best, value, epochs, evaluations + polisher.flights, reason, restarts,
                    polisher.attempts, polisher.flights, polished)  # fmt: skip


def solve_state(task: StateTask) -> StateOutcome:
    """Optimize one state's 25 controls and fly the best deck (see the module docstring)."""
    start = time.perf_counter()
    config = task.config
    program = state_program(task.state, config)
    cost = SwarmCost(program, config)
    seeds = None if task.seed_positions is None else np.array(task.seed_positions, dtype=float)
    result = run_swarm(cost, config, np.random.default_rng(task.seed_sequence()), seeds)
    b = cost.best
    if b is not None and cost.history and cost.history[-1][3] != cost.evaluations:
        # a polish attempt after the last epoch: its flights close the history
        cost.history.append((b.cost, b.miss_distance_m, b.touchdown_speed_mps, cost.evaluations))

    best = result.best_position
    title = f"state_{task.state_id:03d}.inp"
    target, on_terrain, flight = cost.target, cost.on_terrain, config.flight
    text = render_state_text(task.state, best, target, title=title,
                             integrator=flight.integrator, terrain=flight.terrain)  # fmt: skip
    flown = fly(compile_deck(parse_text(text, title)))
    columns = {name: np.asarray(flown.columns[name]) for name in COST_COLUMNS}
    final = evaluate(columns, target, config.cost, flown.status, flown.extrema, on_terrain)
    offsets = flown.target_offset()
    if on_terrain:  # the altitude miss: the height above the local ground
        offsets["altitude"] = float(flown.final["hagl"])
        offsets["distance"] = math.hypot(offsets["horizontal"], offsets["altitude"])
    north, east = local_offsets_m(
        np.array([flown.final["gdlat"]]), np.array([flown.final["long"]]), target
    )

    row: dict[str, object] = {"state_id": task.state_id, "source_index": task.source_index}
    row.update({f"initial_{k}": float(task.state[k]) for k in STATE_COLUMNS if k in task.state})
    row.update({k: float(v) for k, v in zip(NAMES, best, strict=True)})
    row.update(_breakdown_columns(final))
    row.update({
        "pso_best_cost": result.best_value,
        "miss_distance_m": offsets["distance"],
        "horizontal_miss_m": offsets["horizontal"],
        "altitude_miss_m": offsets["altitude"],
        "landed_gdlat": float(flown.final["gdlat"]),
        "landed_long": float(flown.final["long"]),
        "landed_north_m": float(north[0]),
        "landed_east_m": float(east[0]),
        "touchdown_ur_mps": float(flown.final["ur"]),
        "touchdown_vr_mps": float(flown.final["vr"]),
        "touchdown_wr_mps": float(flown.final["wr"]),
        "touchdown_speed_mps": flown.touchdown_speed_mps,
        "propellant_used_n": flown.propellant_used_n,
        "propellant_left_n": float(flown.final["wprop"]),
        "flight_time_s": float(flown.final["time"]),
        "flight_status": flown.status,
        **limit_columns(flown.extrema),
        "epochs": result.epochs,
        "evaluations": result.evaluations,
        "stop_reason": result.stop_reason,
        "restarts": result.restarts,
        "polish_attempts": result.polish_attempts,
        "polish_flights": result.polish_flights,
        "polished": result.polished,
        "seconds": time.perf_counter() - start,
        "status": "done",
    })  # fmt: skip

    trajectory = flown.to_pandas()
    trajectory.insert(0, "state_id", np.int64(task.state_id))
    hist = np.array(cost.history, dtype=float)
    convergence = pd.DataFrame({
        "state_id": np.full(len(hist), task.state_id, dtype=np.int64),
        "epoch": np.arange(len(hist), dtype=np.int64),
        "best_cost": hist[:, 0],
        "best_miss_m": hist[:, 1],
        "best_speed_mps": hist[:, 2],
        "evaluations": hist[:, 3].astype(np.int64),
    })  # fmt: skip
    return StateOutcome(task.state_id, row, trajectory, convergence, text)
