"""Warm-starting the campaign's PSO with a trained generator, and measuring what it saves.

:func:`seed_positions` gives, per state, the first particles of its swarm: the network's
controls (discrete), or the superposed controls followed by the controls of the most
similar training states (interpolated), plus small random perturbations of the first one
to fill ``count``. :func:`measure` runs each state's swarm twice, with and without those
seeds, from the same random stream, and records how many cost evaluations each needed
before its best trajectory landed within ``goal_m`` of the target.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mplcli.ann import predict
from mplcli.ann.flight import clip_controls
from mplcli.ann.model import AnnModel
from mplcli.campaign.config import CampaignConfig
from mplcli.campaign.controls import control_space
from mplcli.errors import MplcliError

Array = NDArray[np.float64]


def check_model(model: AnnModel, target: Mapping[str, float]) -> None:
    """Refuse a model that cannot seed a campaign aiming at ``target``."""
    if model.kind == "continuous":
        raise MplcliError(
            "--warm-start needs a discrete or interpolated model: a continuous network "
            "commands each time step, it does not give the 25 event controls"
        )
    mine = {k: float(model.target[k]) for k in ("lonref", "latrefgd", "altref")}
    theirs = {k: float(target[k]) for k in ("lonref", "latrefgd", "altref")}
    if any(abs(mine[k] - theirs[k]) > 1e-9 for k in mine):
        raise MplcliError(
            f"--warm-start: the model was trained for target {mine}, the campaign aims at "
            f"{theirs}; train a model on campaigns with this target"
        )


def seed_positions(
    model: AnnModel,
    states: pd.DataFrame,
    count: int = 4,
    spread: float = 0.01,
    rng: np.random.Generator | None = None,
    bounds: tuple[Array, Array] | None = None,
) -> list[Array]:
    """Per state, ``count`` seed particles ``(count, 25)`` inside ``bounds``.

    Parameters
    ----------
    count
        Particles to seed per swarm (the rest of the swarm stays random).
    spread
        Standard deviation of the perturbed copies, as a fraction of each control's range.
    bounds
        The campaign's search box (default: the control table's).
    """
    if count < 1:
        raise MplcliError(f"warm start: seed count must be >= 1, got {count}")
    lower, upper = bounds if bounds is not None else control_space().arrays()
    gen = rng if rng is not None else np.random.default_rng(0)
    if model.kind == "discrete":
        first, _ = predict.discrete_controls(model, states)
        extra: list[Array] = [np.empty((0, 25)) for _ in range(len(states))]
    elif model.kind == "interpolated":
        weights = predict.interpolated_weights(model, states)
        first, _ = predict.superpose(model, weights)
        order = np.argsort(-weights, axis=1)[:, : max(count - 1, 0) // 2]
        extra = [model.reference.controls[o] for o in order]
    else:
        raise MplcliError("warm start needs a discrete or interpolated model")
    out = []
    for i in range(len(states)):
        rows = [first[i][None, :], extra[i]]
        need = count - 1 - extra[i].shape[0]
        if need > 0:
            rows.append(first[i] + gen.normal(size=(need, 25)) * spread * (upper - lower))
        seeds = np.clip(np.vstack(rows)[:count], lower, upper)
        out.append(clip_controls(seeds) if bounds is None else seeds)
    return out


@dataclass(frozen=True)
class ArmResult:
    """One state's swarm in one arm: evaluations to the goal (None: never reached)."""

    evaluations_to_goal: int | None
    evaluations: int
    best_miss_m: float
    first_miss_m: float


def evaluations_to(history: list[tuple[float, float, float, int]], goal_m: float) -> int | None:
    """Evaluations spent when the best trajectory first landed within ``goal_m``."""
    for _, miss, _, evaluations in history:
        if miss <= goal_m:
            return int(evaluations)
    return None


def run_arm(state: Mapping[str, float], config: CampaignConfig, seed: np.random.SeedSequence,
            seeds: Array | None, goal_m: float) -> ArmResult:  # fmt: skip
    """One state's swarm (the campaign's options, no restarts), stopped at ``goal_m``."""
    from mplcli.campaign.problem import SwarmCost, state_program
    from mplcli.pso import optimize

    cost = SwarmCost(state_program(state, config), config)
    options = config.pso_options()

    def reached(progress: object) -> bool:
        return bool(cost.history) and cost.history[-1][1] <= goal_m

    optimize(cost, options, rng=np.random.default_rng(seed), seed_positions=seeds,
             callback=reached)  # fmt: skip
    return ArmResult(evaluations_to(cost.history, goal_m), cost.evaluations,
                     float(cost.history[-1][1]), float(cost.history[0][1]))  # fmt: skip


def measure(
    model: AnnModel,
    states: pd.DataFrame,
    config: CampaignConfig,
    count: int = 4,
    goal_m: float = 10.0,
    seed: int = 0,
    progress: bool = True,
) -> pd.DataFrame:
    """Per state: evaluations to ``goal_m`` with and without the warm start."""
    check_model(model, config.target)
    space = config.space.arrays()
    seeds = seed_positions(model, states, count, rng=np.random.default_rng(seed), bounds=space)
    rows = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(states), unit="state", desc="warm start")
    for i, rec in enumerate(states.to_dict("records")):
        state = {k: float(rec[k]) for k in ("gdalt", "gdlat", "long", "velr", "azvelr", "gammar")}
        stream = np.random.SeedSequence(seed, spawn_key=(i,))
        cold = run_arm(state, config, stream, None, goal_m)
        warm = run_arm(state, config, stream, seeds[i], goal_m)
        rows.append(
            {
                "state": int(rec.get("state", i)),
                "cold_evaluations": cold.evaluations_to_goal,
                "warm_evaluations": warm.evaluations_to_goal,
                "cold_budget": cold.evaluations,
                "warm_budget": warm.evaluations,
                "cold_best_miss_m": cold.best_miss_m,
                "warm_best_miss_m": warm.best_miss_m,
                "cold_first_miss_m": cold.first_miss_m,
                "warm_first_miss_m": warm.first_miss_m,
            }
        )
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return pd.DataFrame(rows)


def summarize(table: pd.DataFrame, budget: int) -> dict[str, float]:
    """Reach rates and median evaluations to the goal (a state that never reached it counts
    as the whole budget, so the cold figure is a lower bound), and their ratio."""
    cold = table["cold_evaluations"].astype("float").fillna(budget).to_numpy()
    warm = table["warm_evaluations"].astype("float").fillna(budget).to_numpy()
    return {
        "states": float(len(table)),
        "cold_reached_percent": 100.0 * float(table["cold_evaluations"].notna().mean()),
        "warm_reached_percent": 100.0 * float(table["warm_evaluations"].notna().mean()),
        "cold_median_evaluations": float(np.median(cold)),
        "warm_median_evaluations": float(np.median(warm)),
        "cold_mean_evaluations": float(np.mean(cold)),
        "warm_mean_evaluations": float(np.mean(warm)),
        "median_ratio": float(np.median(cold)) / max(float(np.median(warm)), 1.0),
        "mean_ratio": float(np.mean(cold)) / max(float(np.mean(warm)), 1.0),
    }


def warm_start_seeds(
    model_path: str | Path, states: pd.DataFrame, config: CampaignConfig, count: int, seed: int
) -> tuple[list[Array], str]:
    """What ``mplcli optimize --warm-start MODEL`` hands the campaign: per-state seed
    particles inside the campaign's box, and a label for its manifest."""
    from mplcli.ann.model import load_model

    model = load_model(model_path)
    check_model(model, config.target)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**31,)))
    seeds = seed_positions(model, states, count, rng=rng, bounds=config.space.arrays())
    return seeds, f"{model_path} ({model.kind} ANNTraG {model.identity()[:12]}, {count} seeds)"
