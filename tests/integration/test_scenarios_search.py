"""The scenario decks solved by the search on a bundled handoff state (issue 14, items 3
and 5): the baseline targeted by the projected gradient alone, on a state where it used
to stall at the fold of the touchdown speed; the hover targeted at its speed null 500 m
above the surface, and part 2 from there to the target on a thrust pointed relative to
the ground. Each answer is flown again and checked against the seed's conditions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mplcli.engine import compile_deck, fly
from mplcli.handoff.states import load_states
from mplcli.mission.scenarios import (
    STATE_PARAMS,
    SURFACE_M,
    render_scenario,
    run_scenario,
    scenario_params,
    solve_deck,
)
from mplcli.targeting import PROJECTED_GRADIENT, flight_deck, search, search_spec

#: Row 80 of the bundled states: the fifth of the study's seed-0 sample of 40, where the
#: old projected gradient stalled with the lander stopping just above the surface.
ROW = 80


@pytest.fixture(scope="module")
def state() -> dict[str, float]:
    table, _ = load_states(None)
    row = table.iloc[ROW]
    return {k: float(row[k]) for k in STATE_PARAMS}


def test_the_baseline_is_targeted_by_the_projected_gradient_alone(state: dict) -> None:
    deck = render_scenario("scen_baseline", scenario_params("baseline", state))
    spec = search_spec(deck)
    assert spec is not None and spec.method == PROJECTED_GRADIENT
    program = compile_deck(flight_deck(deck))
    result = search(program, spec)
    assert result.converged, result.message
    final = fly(program, result.solution).final
    assert final["gdalt"] == pytest.approx(SURFACE_M, abs=1e-6)
    assert 0.09 <= final["ur"] <= 2.11 and 0.09 <= final["vr"] <= 2.11
    assert abs(final["wr"] - 2.0) <= 0.05


def test_the_hover_is_reached_500_m_above_the_surface(state: dict) -> None:
    solved = solve_deck(render_scenario("scen_hover1", scenario_params("hover", state)))
    assert solved.result.converged, solved.result.message
    hover = solved.final
    assert abs(hover["gdalt"] - (SURFACE_M + 500.0)) <= 1.0
    assert hover["velr"] == pytest.approx(1.0, abs=1e-6)  # the speed null that ends part 1
    assert abs(hover["ur"]) <= 1.0 and abs(hover["vr"]) <= 1.0
    assert 0.5 <= hover["wr"] <= 1.5 and hover["wprop"] >= 149.0
    assert solved.status == "ok"


#: A hover 500 m above the surface near the target, as part 1 ends.
HOVER = {"gdalt": 3000.0, "azvelr": 72.6, "gammar": -75.0, "gdlat": -15.8397,
         "long": 93.7976, "velr": 1.0, "wgtsg": 1560.0, "wpropi": 270.0}  # fmt: skip


def test_a_tilted_thrust_from_the_hover_accelerates_the_lander_along_the_tilt() -> None:
    # roll 200 (thrust tilted 20 deg toward the east, Euler steering): the east ground
    # speed grows at thrust sin(20 deg) / mass, the north speed does not move; with the
    # aero-angle steering this tilt left the ground speed at the wind's
    params = dict(HOVER, eta1=0.62, pit1=0.0, rol1=200.0, t2=20.0)
    deck = render_scenario("scen_hover2", params)
    trajectory = fly(compile_deck(flight_deck(deck)), {})
    c = trajectory.columns
    phase = (c["event"] == 1) & (c["time"] - c["time"][0] <= 20.0)
    t, vr, ur = c["time"][phase], c["vr"][phase], c["ur"][phase]
    mass = c["weight"][phase] / 3.718
    expected = np.trapezoid(c["thrust"][phase] * math.sin(math.radians(20.0)) / mass, t)
    assert vr[-1] - vr[0] == pytest.approx(expected, rel=0.03)
    assert expected > 15.0  # a real lateral move, not the wind's drift
    assert abs(ur[-1] - ur[0]) < 0.02 * expected


def test_the_hover_part_2_lands_on_the_target(state: dict) -> None:
    rows = run_scenario("hover", state)
    part1, part2 = rows
    assert part1["converged"]
    assert part2["converged"], part2["outcome"]
    assert abs(part2["north_m"]) <= 21.0 and abs(part2["east_m"]) <= 21.0
    assert 0.09 <= part2["ur"] <= 2.11 and 0.09 <= part2["vr"] <= 2.11
    assert abs(part2["wr"] - 2.0) <= 0.05
    assert part2["final_gdalt"] == pytest.approx(SURFACE_M, abs=1.0)
