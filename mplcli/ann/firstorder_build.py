"""``mplcli train-ann --kind first-order``: measure the runs' sensitivities, optionally solve
more states offline (densification), and save the model (:mod:`mplcli.ann.firstorder`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mplcli.ann import datasets as ds
from mplcli.ann import firstorder as fo
from mplcli.ann.flight import fly_mpl
from mplcli.ann.runs import SPHERICAL, TrainingSet, load_runs, match_states
from mplcli.errors import MplcliError
from mplcli.pipeline.states import load_states


@dataclass(frozen=True)
class FirstOrderOptions:
    """How the model is built (``mplcli train-ann --kind first-order`` options)."""

    step: float = 0.002
    velocity_weight: float = 10.0
    densify: int = 0
    densify_states: str | None = None
    densify_rounds: int = 2
    densify_iterations: int = 3
    densify_speed_mps: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.step < 0.1:
            raise MplcliError(f"--fd-step must be in (0, 0.1) of each range, got {self.step}")
        if self.velocity_weight < 0:
            raise MplcliError(f"--velocity-weight must be >= 0, got {self.velocity_weight}")
        if self.densify < 0 or self.densify_rounds < 1 or self.densify_iterations < 0:
            raise MplcliError("--densify must be >= 0, --densify-rounds >= 1, "
                              "--densify-iterations >= 0")  # fmt: skip


@dataclass(frozen=True, eq=False)
class FirstOrderResult:
    """The saved model and what building it did."""

    model: fo.FirstOrderModel
    path: Path
    n_run_states: int
    n_known: int
    densified: int
    candidates: int
    flights: int


def _candidates(ts: TrainingSet, opts: FirstOrderOptions) -> pd.DataFrame:
    table, label = load_states(opts.densify_states)
    seen = match_states(table, ts.initial)
    pool = np.flatnonzero(~seen)
    if pool.size == 0:
        raise MplcliError(f"--densify: every state of {label} is already in the runs")
    rng = np.random.default_rng(np.random.SeedSequence(opts.seed, spawn_key=(7,)))
    take = rng.choice(pool, size=min(opts.densify, pool.size), replace=False)
    out = table.iloc[np.sort(take)].copy()
    if "source_index" not in out:
        out["source_index"] = np.sort(take).astype(np.int64)
    return out.reset_index(drop=True)


def _known_set(
    ts: TrainingSet,
    sens: fo.Sensitivities,
    source_index: np.ndarray,
    trajectories: tuple[pd.DataFrame, ...],
    miss: np.ndarray,
) -> TrainingSet:
    initial = ds.state_table(sens.spherical)
    initial.insert(0, "source_index", source_index.astype(np.int64))
    initial.insert(0, "state_id", np.arange(len(initial), dtype=np.int64))
    initial.insert(0, "run", "first-order")
    return TrainingSet(initial=initial, controls=sens.controls, terminal=np.zeros((len(sens), 6)),
                       miss_distance_m=miss, touchdown_speed_mps=np.zeros(len(sens)),
                       trajectories=trajectories, target=dict(ts.target),
                       sources=ts.sources)  # fmt: skip


def build(
    runs: tuple[str, ...],
    output: str,
    opts: FirstOrderOptions,
    success_m: float = 10.0,
    success_mps: float = 5.0,
    echo: Callable[[str], None] | None = None,
) -> FirstOrderResult:
    """Measure, densify, save (see the module docstring)."""
    say = echo or (lambda _msg: None)
    ts = load_runs(runs)
    good_rows = ts.successful(success_m, success_mps)
    if not good_rows.any():
        raise MplcliError(f"no trajectory in {', '.join(runs)} landed within {success_m:g} m "
                          f"and {success_mps:g} m/s")  # fmt: skip
    good = ts.subset(good_rows)
    target = dict(ts.target)
    say(f"measuring the sensitivities of {len(good)} optimized states "
        f"({1 + 2 * 25 + 2 * len(fo.OTHER)} flights each)")  # fmt: skip
    sens = fo.measure(good.initial[list(SPHERICAL)].to_numpy(float), good.controls, target,
                      opts.step)  # fmt: skip
    flights = len(good) * (1 + 2 * 25 + 2 * len(fo.OTHER))
    source_index = good.initial["source_index"].to_numpy(np.int64)
    trajectories: list[pd.DataFrame] = list(good.trajectories)
    miss = good.miss_distance_m.copy()
    seen_spherical = [ts.initial[list(SPHERICAL)].to_numpy(float)]
    densified = candidates = 0
    if opts.densify:
        cand = _candidates(ts, opts)
        candidates = len(cand)
        seen_spherical.append(cand[list(SPHERICAL)].to_numpy(float))
        for r, rows in enumerate(np.array_split(np.arange(len(cand)), opts.densify_rounds)):
            part = cand.iloc[rows].reset_index(drop=True)
            res = fo.densify(sens, part[list(SPHERICAL)].to_numpy(float), target,
                             opts.densify_iterations, success_m, opts.densify_speed_mps,
                             opts.velocity_weight)  # fmt: skip
            flights += res.flights
            if len(res.known):
                flown = fly_mpl(ds.state_table(res.known.spherical), res.known.controls, target)
                flights += len(res.known)
                trajectories.extend(flown.trajectories)
                miss = np.concatenate([miss, flown.miss_distance_m])
                source_index = np.concatenate(
                    [source_index, part["source_index"].to_numpy(np.int64)[res.accepted]]
                )
                sens = fo.Sensitivities.concat([sens, res.known])
            densified += len(res.known)
            say(f"densify round {r + 1}/{opts.densify_rounds}: {len(res.known)} of {len(part)} "
                f"new states solved (<= {success_m:g} m, <= {opts.densify_speed_mps:g} m/s); "
                f"{len(sens)} known")  # fmt: skip
    known = _known_set(ts, sens, source_index, tuple(trajectories), miss)
    reference = ds.build_reference(known, known.trajectories)
    reference = replace(reference, run_spherical=np.vstack(seen_spherical))
    meta: dict[str, Any] = {
        "training": {
            "runs": list(ts.sources), "states": len(ts), "successful_states": len(good),
            "known_states": len(sens), "densified": densified, "densify_candidates": candidates,
            "flights": flights,
            "options": {"fd_step": opts.step, "densify": opts.densify,
                        "densify_states": opts.densify_states or "bundled",
                        "densify_rounds": opts.densify_rounds,
                        "densify_iterations": opts.densify_iterations,
                        "densify_speed_mps": opts.densify_speed_mps, "seed": opts.seed,
                        "success_m": success_m, "success_mps": success_mps},
        },
    }  # fmt: skip
    model = fo.FirstOrderModel(sens, reference, target, opts.velocity_weight, meta)
    path = fo.save(model, output)
    return FirstOrderResult(model, path, len(ts), len(sens), densified, candidates, flights)
