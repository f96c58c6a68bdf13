"""The campaign's polish: least-squares targeting of the touchdown from a swarm's best."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mplcli.campaign.config import PolishSettings, load_config
from mplcli.campaign.polish import polish
from mplcli.campaign.problem import SwarmCost, run_swarm, state_program
from mplcli.errors import MplcliError
from mplcli.generators.warmstart import options_for, warm_start_seeds
from mplcli.handoff.states import load_states

SETTINGS = PolishSettings(enabled=True)


def _linear(a: np.ndarray, b: np.ndarray, tol: float, seen: list[np.ndarray]):
    """A flyer whose residuals are ``a x - b`` and whose cost is 0 within ``tol`` of them."""

    def fly(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seen.append(x.copy())
        r = x @ a.T - b
        norm = np.linalg.norm(r, axis=1)
        return r, np.where(norm <= tol, 0.0, norm)

    return fly


def test_a_linear_target_is_met_within_a_few_jacobians() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(7, 25)), rng.normal(size=7) * 100.0
    lower, upper = np.full(25, -1e3), np.full(25, 1e3)
    seen: list[np.ndarray] = []
    out = polish(_linear(a, b, 1e-3, seen), np.zeros(25), lower, upper, SETTINGS)
    assert out.solved and out.value == 0.0
    assert np.linalg.norm(a @ out.position - b) <= 1e-3
    # the trust region grows from the start over a few steps: at most ten Jacobians
    assert out.flights == sum(len(x) for x in seen) <= 1 + 10 * 26


def test_no_flight_leaves_the_box_and_the_budget_holds() -> None:
    rng = np.random.default_rng(4)
    a = rng.normal(size=(7, 25))
    lower, upper = np.zeros(25), np.ones(25)
    b = a @ np.full(25, 3.0)  # the solution lies outside the box: never met
    seen: list[np.ndarray] = []
    settings = replace(SETTINGS, flights=120)
    out = polish(_linear(a, b, 1e-6, seen), np.ones(25), lower, upper, settings)
    flown = np.vstack(seen)
    assert not out.solved and out.flights <= 120 and out.flights == len(flown)
    assert (flown >= lower).all() and (flown <= upper).all()
    # the best point flown is the one reported, and it is no worse than the start
    costs = np.linalg.norm(flown @ a.T - b, axis=1)
    assert out.value == pytest.approx(costs.min(), rel=1e-12) and costs.min() <= costs[0]


def test_a_start_too_far_away_costs_one_flight() -> None:
    a, seen = np.eye(7, 25), []
    b = np.full(7, 5000.0)  # the "miss" (first three residuals) is 8.7 km
    out = polish(_linear(a, b, 1e-6, seen), np.zeros(25), np.full(25, -1e4), np.full(25, 1e4),
                 SETTINGS)  # fmt: skip
    assert out.flights == 1 and not out.solved


@pytest.fixture(scope="module")
def near_state() -> tuple[SwarmCost, np.ndarray]:
    """Bundled handoff state 276 and the bundled generator's seeds for it (its best seed
    lands about 62 m off at 2.7 m/s)."""
    config = load_config()
    table, _ = load_states(None)
    states = table.iloc[[276]].reset_index(drop=True)
    seeds, _ = warm_start_seeds("bundled", states, config, options_for("bundled", 24, None, None),
                                0)  # fmt: skip
    cost = SwarmCost(state_program(states.iloc[0].to_dict(), config), config)
    return cost, seeds[0]


def test_from_the_generators_seed_the_touchdown_meets_the_goal(
    near_state: tuple[SwarmCost, np.ndarray],
) -> None:
    cost, seeds = near_state
    start = cost.breakdowns(seeds)
    k = int(np.argmin([b.cost for b in start]))
    assert start[k].miss_distance_m > 10.0  # not at the goal to begin with
    lower, upper = cost.config.space.arrays()
    out = polish(cost.touchdown, seeds[k], lower, upper, SETTINGS)
    assert out.solved and out.flights <= SETTINGS.flights
    (again,) = cost.breakdowns(out.position[None, :])  # the same cost, flown afresh
    assert again.cost == 0.0 and again.miss_distance_m <= 1.0 and again.touchdown_speed_mps <= 1.0


def test_a_campaign_swarm_stops_at_the_polished_goal(
    near_state: tuple[SwarmCost, np.ndarray],
) -> None:
    cost, seeds = near_state
    config = cost.config
    fresh = SwarmCost(cost.program, config)
    run = run_swarm(fresh, config, np.random.default_rng(0), seeds)
    assert run.stop_reason == "goal" and run.polished and run.polish_attempts >= 1
    assert run.best_value == 0.0 and run.evaluations == fresh.evaluations
    off = replace(config, polish=replace(config.polish, enabled=False))
    alone = SwarmCost(cost.program, off)
    pso = run_swarm(alone, replace(off, swarm=replace(off.swarm, epochs=5)),
                    np.random.default_rng(0), seeds)  # fmt: skip
    assert pso.polish_attempts == 0 and pso.evaluations == 6 * 24  # epoch 0 and 5 more


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [("attempts", 0, "attempts must be an integer >= 1"),
     ("flights", 2.5, "flights must be an integer >= 1"),
     ("improvement", 0.0, "improvement must be in (0, 1]"),
     ("step_fraction", -1e-4, "step_fraction must be a number > 0"),
     ("enabled", "yes", "enabled must be true or false")],
)  # fmt: skip
def test_bad_polish_settings_name_the_key(key: str, value: object, message: str) -> None:
    with pytest.raises(MplcliError, match=r"\[polish\] " + message.replace("(", r"\(")
                       .replace(")", r"\)").replace("[", r"\[")):  # fmt: skip
        load_config(overrides={"polish": {key: value}})
