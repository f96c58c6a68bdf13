"""POST's search (issue 14): targeting and optimization against closed-form answers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mplcli.deck import parse_text
from mplcli.deck.writer import write_deck
from mplcli.engine import compile_deck, fly
from mplcli.targeting import (
    CONVERGED,
    INFEASIBLE,
    ITERATION_LIMIT,
    PROJECTED_GRADIENT,
    SQP,
    TRAJECTORY_FAILED,
    Condition,
    Cost,
    Flyer,
    Independent,
    SearchSpec,
    finite_differences,
    flight_deck,
    search,
    search_spec,
    solved_deck,
)

MU = 4.282837e13
R = 3389500.0
PLANET = (
    "npc(3) = 4, npc(4) = 2, npc(16) = 1, atmos = 'none',\n"
    f"  re = {R}, rp = {R}, omega = 0.0, go = 3.71, altmin = -1.0e7,\n"
)
METHODS = [PROJECTED_GRADIENT, SQP]


def shot(search: str, velr: float = 500.0, gammar: float = 45.0) -> str:
    """A vacuum ballistic shot due north from the equator of a spherical planet, landing
    at event 3 when gdalt falls back to 0; gdlat at event 3 is the range angle."""
    return f"""l$search
{search}
 $
l$gendat
  event = 1, 0.0,
  {PLANET}  mu = {MU}, wgtsg = 3710.0, gdlat = 0.0, long = 0.0, gdalt = 0.0,
  velr = {velr}, gammar = {gammar}, azvelr = 0.0, dt = 0.1,
 $
l$gendat
  event = 2, 0.0, critr = 'tdurp', value = 1.0,
 $
l$gendat
  event = 3, 0.0, critr = 'gdalt', value = 0.0, endprb = 1,
 $
"""


def burn(search: str) -> str:
    """A constant 3000 N vacuum burn along the velocity, without gravity, ended at event 2
    (its criterion value is the burn time), then a 1 s coast."""
    return f"""l$search
{search}
 $
l$gendat
  event = 1, 0.0,
  {PLANET}  mu = 0.0, wgtsg = 3710.0, wpropi = 1855.0, gdlat = 0.0, long = 0.0,
  gdalt = 100000.0, velr = 100.0, gammar = 0.0, azvelr = 90.0, dt = 0.1,
  iengmf(1) = 1, iwpf(1) = 1, ispv(1) = 300.0,
 $
l$tab
  table = 'tvc1t', 0, 3000.0,
 $
l$tab
  table = 'pi1t', 0, 0.0,
 $
l$gendat
  event = 2, 0.0, critr = 'tdurp', value = 20.0, iengmf(1) = 0,
 $
l$gendat
  event = 3, 0.0, critr = 'tdurp', value = 1.0, endprb = 1,
 $
"""


def solve(text: str, method: int, **changes: object):  # type: ignore[no-untyped-def]
    deck = parse_text(text, "search.inp")
    spec = search_spec(deck)
    assert spec is not None
    spec = dataclasses.replace(spec, method=method, **changes)  # type: ignore[arg-type]
    program = compile_deck(flight_deck(deck))
    return deck, program, search(program, spec)


def speed_for_range(psi_deg: float, gamma_deg: float) -> float:
    """Launch speed that carries a vacuum shot over the range angle psi (same radius)."""
    t, g = math.tan(math.radians(psi_deg) / 2), math.radians(gamma_deg)
    nu = t / (math.sin(g) * math.cos(g) + t * math.cos(g) ** 2)
    return math.sqrt(nu * MU / R)


@pytest.mark.parametrize("method", METHODS)
def test_targets_a_ballistic_shot_to_a_given_range(method: int) -> None:
    text = shot(
        "  srchm = 4, indvr = 'velr', indph = 1,\n"
        "  depvr = 'gdlat', depph = 3, depval = 1.0, deptl = 1e-7,"
    )
    _, _, result = solve(text, method)
    assert result.converged and result.outcome == CONVERGED
    (velr,) = result.values
    assert velr == pytest.approx(speed_for_range(1.0, 45.0), rel=1e-6)
    assert abs(result.errors[0]) <= 1e-7


@pytest.mark.parametrize("method", METHODS)
def test_targets_a_constant_thrust_burn_to_a_given_speed(method: int) -> None:
    text = burn(
        "  srchm = 4, indvr = 'tdurp', indph = 2, u = 20.0, umin = 1.0, umax = 100.0,\n"
        "  depvr = 'velr', depph = 2, depval = 400.0, deptl = 1e-6,"
    )
    _, _, result = solve(text, method)
    m0, c = 1000.0, 300.0 * 3.71
    mdot = 3000.0 / c
    expected = m0 / mdot * (1.0 - math.exp(-(400.0 - 100.0) / c))  # rocket equation
    assert result.converged
    assert result.values[0] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_finds_the_slowest_shot_to_a_range_a_constrained_optimum(method: int) -> None:
    # minimize the launch speed subject to range >= 1 deg: on a sphere the answer is
    # gamma = (180 - psi) / 4 and nu = 2 sin(psi/2) / (1 + sin(psi/2))
    text = shot(
        "  srchm = 4, opt = -1, optvar = 'velr', optph = 1, opttl = 1e-9,\n"
        "  indvr = 'velr', 'gammar', indph = 1, 1,\n"
        "  depvr = 'gdlat', depph = 3, depval = 1.0, deptl = 1e-5, idepvr = 1,"
    )
    _, _, result = solve(text, method, max_iterations=60)
    psi = math.radians(1.0)
    v_min = math.sqrt(2 * math.sin(psi / 2) / (1 + math.sin(psi / 2)) * MU / R)
    velr, gammar = result.values
    assert result.converged, result.message
    assert velr == pytest.approx(v_min, rel=1e-7)
    assert gammar == pytest.approx(44.75, abs=0.02)
    assert result.errors[0] <= 1e-5
    assert v_min < speed_for_range(1.0, 45.0)  # the optimum is not the first guess's angle


@pytest.mark.parametrize("method", METHODS)
def test_one_sided_conditions_that_hold_leave_the_first_guess(method: int) -> None:
    text = shot(
        "  srchm = 4, indvr = 'velr', indph = 1,\n"
        "  depvr = 'gdlat', 'gdlat', depph = 3, 3, depval = 0.5, 5.0,\n"
        "  deptl = 1e-6, 1e-6, idepvr = 1, -1,"
    )
    _, _, result = solve(text, method)
    assert result.converged and len(result.iterations) == 1
    assert result.values == (500.0,) and result.errors == (0.0, 0.0)


@pytest.mark.parametrize("method", METHODS)
def test_a_violated_one_sided_condition_is_met_at_its_bound(method: int) -> None:
    # the 500 m/s first guess flies 1.14 deg; at most 0.8 deg needs a slower shot
    text = shot(
        "  srchm = 4, indvr = 'velr', indph = 1,\n"
        "  depvr = 'gdlat', depph = 3, depval = 0.8, deptl = 1e-6, idepvr = -1,"
    )
    _, program, result = solve(text, method)
    assert result.converged and result.errors[0] <= 1e-6
    (velr,) = result.values
    assert velr < 500.0
    assert fly(program, result.solution).final["gdlat"] <= 0.8 + 1e-6
    assert velr == pytest.approx(speed_for_range(0.8, 45.0), rel=1e-4)


def test_one_sided_at_least_and_maximizing_against_a_bound() -> None:
    # maximize the range with the speed bounded above: the optimum sits on umax, at
    # gamma = (180 - psi) / 4
    text = shot(
        "  srchm = 4, opt = 1, optvar = 'gdlat', optph = 3, opttl = 1e-10,\n"
        "  indvr = 'velr', 'gammar', indph = 1, 1, umax = 450.0, 80.0,\n"
        "  umin = 100.0, 10.0, u = 400.0, 30.0,"
    )
    _, _, result = solve(text, SQP, max_iterations=60)
    velr, gammar = result.values
    assert result.converged, result.message
    assert velr == pytest.approx(450.0)
    nu = 450.0**2 * R / MU
    psi = 2 * math.asin(nu / (2 - nu))  # the largest range angle at this speed
    assert result.cost == pytest.approx(math.degrees(psi), rel=1e-7)
    assert gammar == pytest.approx((180.0 - math.degrees(psi)) / 4, abs=0.02)


def test_finite_differences_flown_as_a_batch_equal_those_flown_one_at_a_time() -> None:
    text = shot(
        "  srchm = 4, opt = -1, optvar = 'velr', optph = 1,\n"
        "  indvr = 'velr', 'gammar', 'tdurp', indph = 1, 1, 2, pert = 0.01, 0.001, 0.01,\n"
        "  depvr = 'gdlat', 'wr', depph = 3, 3, depval = 1.0, 0.0, deptl = 1e-5, 1.0,"
    )
    deck = parse_text(text, "fd.inp")
    spec = search_spec(deck)
    assert spec is not None
    program = compile_deck(flight_deck(deck))
    x = np.array([480.0, 40.0, 1.5])
    batch_flyer, single_flyer = Flyer(program, spec), Flyer(program, spec)
    batch = finite_differences(batch_flyer, x)
    single = finite_differences(single_flyer, x, one_at_a_time=True)
    assert batch is not None and single is not None
    assert batch_flyer.batches == 1 and single_flyer.batches == 4
    assert batch_flyer.flights == single_flyer.flights == 4
    assert np.array_equal(batch.jacobian, single.jacobian)
    assert np.array_equal(batch.cost_gradient, single.cost_gradient)
    assert batch.jacobian.shape == (2, 3) and np.all(batch.steps == [0.01, 0.001, 0.01])
    # and they are derivatives: gdlat grows with speed, the cost is velr itself
    assert batch.jacobian[0, 0] > 0 and batch.cost_gradient[0] == pytest.approx(1.0)


def test_each_iteration_flies_its_gradient_as_one_batch() -> None:
    text = shot(
        "  srchm = 4, indvr = 'velr', 'gammar', indph = 1, 1,\n"
        "  depvr = 'gdlat', depph = 3, depval = 1.0, deptl = 1e-6,"
    )
    deck = parse_text(text, "count.inp")
    spec = search_spec(deck)
    assert spec is not None
    program = compile_deck(flight_deck(deck))
    sizes: list[int] = []
    flyer = Flyer(program, spec)
    real = flyer.fly
    flyer.fly = lambda p: (sizes.append(len(np.atleast_2d(p))), real(p))[1]  # type: ignore[method-assign]
    grad = finite_differences(flyer, np.array([500.0, 45.0]))
    assert grad is not None and sizes == [3]  # the point and both perturbations together


def test_bounds_that_forbid_the_target_are_infeasible() -> None:
    text = shot(
        "  srchm = 4, indvr = 'velr', indph = 1, umin = 100.0, umax = 300.0, u = 250.0,\n"
        "  depvr = 'gdlat', depph = 3, depval = 1.0, deptl = 1e-6,"
    )
    for method in METHODS:
        _, _, result = solve(text, method)
        assert not result.converged and result.outcome == INFEASIBLE, result.message
        assert result.values[0] == pytest.approx(300.0)
        assert "gdlat@3" in result.message


def test_the_iteration_limit_stops_the_search() -> None:
    text = shot(
        "  srchm = 4, maxitr = 1, indvr = 'velr', 'gammar', indph = 1, 1,\n"
        "  depvr = 'gdlat', 'wr', depph = 3, 3, depval = 2.0, 330.0,\n"
        "  deptl = 1e-9, 1e-9,"
    )
    _, _, result = solve(text, PROJECTED_GRADIENT)
    assert result.outcome == ITERATION_LIMIT and not result.converged
    assert len(result.iterations) == 2 and "1 iterations (maxitr)" in result.message


def test_a_first_guess_that_does_not_fly_is_reported() -> None:
    text = shot(
        "  srchm = 4, indvr = 'velr', indph = 1, u = 2000.0,\n"
        "  depvr = 'gdlat', depph = 3, depval = 1.0, deptl = 1e-6,"
    )
    text = text.replace("dt = 0.1,", "dt = 0.1, maxtim = 100.0,")
    _, _, result = solve(text, PROJECTED_GRADIENT)
    assert result.outcome == TRAJECTORY_FAILED and "maxtim" in result.message


def test_solved_deck_flies_the_solution_and_turns_the_search_off() -> None:
    text = shot(
        "  srchm = 4, indvr = 'velr', 'tdurp', indph = 1, 2,\n"
        "  depvr = 'gdlat', 'time', depph = 3, 2, depval = 1.0, 1.25,\n"
        "  deptl = 1e-7, 1e-9,"
    )
    deck, program, result = solve(text, PROJECTED_GRADIENT)
    assert result.converged
    written = write_deck(solved_deck(deck, result))
    again = parse_text(written, "solved.inp")
    assert again.search["srchm"] == 0 and search_spec(again) is None
    assert again.event(2.0).value == pytest.approx(1.25)
    flown = fly(compile_deck(flight_deck(again)))
    expected = fly(program, result.solution)
    assert dict(flown.final) == dict(expected.final)


def test_a_hand_built_spec_and_its_checks() -> None:
    deck = parse_text(shot("  srchm = 0,"), "hand.inp")
    assert search_spec(deck) is None
    program = compile_deck(flight_deck(deck))
    spec = SearchSpec(
        method=SQP,
        independents=(Independent((1.0, "velr", None), 500.0, 100.0, 900.0, 0.01),),
        conditions=(Condition("dprng1", 3.0, 50000.0, 1e-3),),
    )
    result = search(program, spec)
    assert result.converged
    assert fly(program, result.solution).target_offset()["horizontal"] == pytest.approx(
        50000.0, abs=1e-3
    )
    with pytest.raises(Exception, match="gammar@2 is not a numeric input"):
        search(
            program,
            dataclasses.replace(spec, independents=(Independent((2.0, "gammar", None), 45.0),)),
        )
    with pytest.raises(Exception, match="needs end conditions, a cost, or both"):
        SearchSpec(method=SQP, independents=spec.independents)
    with pytest.raises(Exception, match="must lie within"):
        Independent((1.0, "velr", None), 50.0, 100.0, 900.0)
        SearchSpec(
            method=SQP,
            independents=(Independent((1.0, "velr", None), 50.0, 100.0, 900.0),),
            cost=Cost("velr", 1.0, -1),
        )


def test_radians_with_ifdeg_zero() -> None:
    text = shot(
        "  srchm = 5, ifdeg = 0, indvr = 'velr', indph = 1,\n"
        f"  depvr = 'gdlat', depph = 3, depval = {math.radians(1.0)!r}, deptl = 1e-9,"
    )
    _, _, result = solve(text, SQP)
    assert result.converged
    assert result.spec.conditions[0].target == pytest.approx(1.0)
    assert result.values[0] == pytest.approx(speed_for_range(1.0, 45.0), rel=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_propellant_is_targeted_from_a_burn_that_runs_dry(method: int) -> None:
    # 1855 N of propellant at 3000 / 300 = 10 N/s runs dry after 185.5 s; from a 200 s
    # burn the engine's wprop is 0 and flat, but the search reads the deficit, so it
    # finds the burn that leaves 500 N: (1855 - 500) / 10 = 135.5 s
    text = burn(
        "  srchm = 4, indvr = 'value', indph = 2, u = 200.0, umin = 1.0, umax = 300.0,\n"
        "  depvr = 'wprop', depph = 2, depval = 500.0, deptl = 1e-6,"
    ).replace("value = 20.0, iengmf(1) = 0", "value = 200.0, iengmf(1) = 0")
    _, _, result = solve(text, method)
    assert result.converged, result.message
    assert result.values[0] == pytest.approx(135.5, rel=1e-6)


def test_wprop_after_the_engine_ran_dry_reads_as_the_propellant_lacked() -> None:
    text = burn(
        "  srchm = 4, indvr = 'value', indph = 2, u = 200.0, umin = 1.0, umax = 300.0,\n"
        "  depvr = 'wprop', depph = 2, depval = 0.0, deptl = 1.0,"
    ).replace("value = 20.0, iengmf(1) = 0", "value = 200.0, iengmf(1) = 0")
    deck = parse_text(text, "dry.inp")
    spec = search_spec(deck)
    assert spec is not None
    flyer = Flyer(compile_deck(flight_deck(deck)), spec)
    ev = flyer.fly(np.array([[200.0], [100.0]]))
    # dry at 185.5 s: 14.5 s short at the weight left, 3710 - 1855 N, over ispv = 300 s
    assert ev.values[0, 0] == pytest.approx(-(3710.0 - 1855.0) / 300.0 * 14.5, rel=1e-6)
    assert ev.values[1, 0] == pytest.approx(1855.0 - 1000.0, rel=1e-9)  # not dry: wprop
