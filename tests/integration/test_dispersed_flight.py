"""Dispersed MPL descents flown: a case flown in a batch lands where ``mplcli run --set``
flies it alone, the undispersed case flies as the deck does, and each model reaches the
engine as drawn (density, winds, drag and lift, mass, thrust read back from the records)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from mplcli.cli import cli
from mplcli.deck import load_deck, with_overrides
from mplcli.engine import compile_deck, fly
from mplcli.engine import layout as L
from mplcli.errors import MplcliError
from mplcli.mission.dispersed import (
    NAV_SEED_MAX,
    _table_at,
    disperse,
    fly_cases,
    navigation_seed,
)

MPL = Path(__file__).resolve().parents[2] / "decks" / "mpl.inp"
CASES = range(6)


@pytest.fixture(scope="module")
def deck():
    return load_deck(MPL)


@pytest.fixture(scope="module")
def dispersed(deck):
    return disperse(deck)


@pytest.fixture(scope="module")
def batch(dispersed):
    return fly_cases(dispersed, CASES)


def test_a_case_flown_in_a_batch_lands_where_mplcli_run_flies_it_alone(tmp_path, dispersed, batch):
    k = 4
    args = ["run", str(MPL)]
    for text in dispersed.overrides(k):
        args += ["--set", text]
    out = tmp_path / "case4.parquet"
    result = CliRunner().invoke(cli, [*args, "-o", str(out)])
    assert result.exit_code == 0, result.output
    alone = pq.read_table(out).to_pandas().iloc[-1]
    final = batch.trajectory(k).final
    for name in ("time", "gdalt", "gdlat", "long", "velr", "wprop"):
        assert alone[name] == final[name], name
    assert batch.status_names == ["ok"] * len(CASES)


def test_a_case_lands_the_same_alone_in_any_batch_and_on_any_number_of_threads(dispersed, batch):
    alone = fly_cases(dispersed, [3], record=False)
    assert np.array_equal(alone.final[0], batch.final[3])
    threaded = fly_cases(dispersed, [5, 3], record=False, threads=2)
    assert np.array_equal(threaded.final[1], batch.final[3])
    assert np.array_equal(threaded.final[0], batch.final[5])


def test_the_undispersed_case_flies_as_the_deck_does(deck, dispersed, batch):
    nominal = fly(dispersed.program, record=False).target_offset()
    stock = fly(compile_deck(deck), record=False).target_offset()
    assert abs(nominal["distance"] - stock["distance"]) < 1e-6
    misses = batch.target_offsets()["distance"]
    assert np.all(np.abs(misses - nominal["distance"]) > 1.0)  # every case moved
    assert len(set(misses.round(3))) == len(CASES)


def test_each_model_reaches_the_engine_as_drawn(deck, dispersed, batch):
    k = 1
    case = dispersed.dispersions.case(k)
    v = case.vehicle
    c = batch.trajectory(k).columns
    h, event = c["gdalt"], c["event"]
    gasr = dispersed.program.arrays["s0"][L.S["gasr"]]
    density = c["rho"] * gasr * c["atem"] / c["pres"]  # the multiplier on the deck's density
    assert np.allclose(density, case.density.multiplier(h), rtol=1e-12, atol=0.0)
    north, east = case.wind.at(h)
    first = deck.events[0].tables
    assert np.allclose(c["uw"], _table_at(first["vwut"], 0.0, h) + north, rtol=0.0, atol=1e-9)
    assert np.allclose(c["vw"], _table_at(first["vwvt"], 0.0, h) + east, rtol=0.0, atol=1e-9)

    chute, foil, lander = event < 22, (event >= 25) & (event < 250), event >= 250
    assert np.allclose(c["cdp1"][event < 250], 0.41 * v.parachute_cd, rtol=1e-14)
    assert np.allclose(c["cd"][chute], 1.7, rtol=1e-14)
    assert np.allclose(c["cd"][foil], 0.41 * v.parafoil_cd, rtol=1e-14)
    assert np.allclose(c["cl"][foil], 0.41 * v.parafoil_cl, rtol=1e-14)
    assert np.allclose(c["cd"][lander], 2.0, rtol=1e-14) and not np.any(c["cl"][lander])

    dry = lambda w: 372.0 + v.mass * (w - 372.0)  # noqa: E731 - the dry weight scaled
    assert c["weight"][0] == pytest.approx(dry(2176.811), rel=1e-14)
    opened = np.flatnonzero(event == 22)[0]
    assert c["weight"][opened] == pytest.approx(dry(1937.297), rel=1e-14)
    dropped = np.flatnonzero(event == 250)[0]
    assert c["weight"][dropped] == pytest.approx(dry(1937.297) - v.mass * 276.702, rel=1e-12)

    burning = c["thrust"] > 0.0
    assert burning.sum() > 20  # the 48 s burn, recorded every 2 s and at its events
    vacuum = c["thrust"][burning] + 0.2 * c["pres"][burning]  # thrust = eta tvc1t - ae1t p
    assert np.allclose(vacuum, c["eta"][burning] * 2800.0 * v.thrust, rtol=1e-12)


def test_a_deck_whose_tables_share_a_slot_flies_each_case_as_alone(deck):
    # the same north and east wind: one pool slot in the nominal program, two once dispersed
    vwut = deck.events[0].tables["vwut"]
    pairs = ", ".join(f"{x!r}, {v!r}" for x, v in zip(vwut.x, vwut.values, strict=True))
    same = f"table@1='vwvt', 1, 'gdalt', {len(vwut.x)}, 1, 1, 1, {pairs}"
    twin = disperse(with_overrides(deck, [same]))
    flown = fly_cases(twin, [2, 0], record=False)
    for row, k in enumerate([2, 0]):
        alone = fly(compile_deck(twin.case_deck(k)), record=False).final
        assert flown.final[row, L.O_GDLAT] == alone["gdlat"]
        assert flown.final[row, L.O_LONG] == alone["long"]


def test_controls_fly_with_the_dispersions_and_may_not_override_them(dispersed):
    banks = [10.0, 30.0]
    flown = fly_cases(dispersed, [1, 2], params={"bnkpc(1)@30": banks}, record=False)
    for row, (k, bank) in enumerate(zip([1, 2], banks, strict=True)):
        deck = with_overrides(dispersed.case_deck(k), [f"bnkpc(1)@30={bank!r}"])
        alone = fly(compile_deck(deck), record=False).final
        assert flown.final[row, L.O_LONG] == alone["long"]
    with pytest.raises(MplcliError, match="which the dispersions set per case"):
        fly_cases(dispersed, [1], params={"drgpk(1)": 1.0})


def test_each_case_carries_its_navigation_errors_into_the_engine_inputs(deck, dispersed, batch):
    first = deck.events[0].number
    program = batch.program
    seeds = []
    for row, k in enumerate(CASES):
        nav = dispersed.dispersions.case(k).navigation
        values = batch.values[row]
        bias = [values[program.column_of((first, "navb", i))] for i in range(1, 7)]
        sigma = [values[program.column_of((first, "navs", i))] for i in range(1, 7)]
        assert np.array_equal(bias, nav.bias) and np.array_equal(sigma, nav.noise_sigma)
        seed = values[program.column_of((first, "navsd", None))]
        assert seed == navigation_seed(dispersed.dispersions.case(k)) and seed >= 1
        seeds.append(seed)
    assert len(set(seeds)) == len(CASES)  # each case its own noise
    # drawn from the case's own stream: the same whatever else is drawn, and re-flyable
    again = disperse(deck).dispersions.case(CASES[-1])
    assert navigation_seed(again) == seeds[-1]
    sets = dispersed.overrides(CASES[-1])
    assert f"navsd@{first:g}={int(seeds[-1])}" in sets
    assert navigation_seed(dispersed.dispersions.nominal_case()) == 0


def test_the_navigation_seed_is_uniform_over_its_range(dispersed):
    draws = np.array([navigation_seed(dispersed.dispersions.case(k)) for k in range(400)])
    assert draws.min() >= 1 and draws.max() <= NAV_SEED_MAX
    # a uniform draw: the mean within 4 standard errors of the middle
    mean, se = (1 + NAV_SEED_MAX) / 2, NAV_SEED_MAX / np.sqrt(12 * len(draws))
    assert abs(draws.mean() - mean) < 4 * se


def test_a_case_without_navigation_noise_has_no_noise_seed(deck):
    from mplcli.environment.dispersed import DescentDispersions, NavigationDispersion

    still = NavigationDispersion(
        (1.0, 1.0, 1.0), (0.1, 0.1, 0.1), (0.0,) * 3, (0.0,) * 3, 0.01, 0.0
    )  # a ranged bias, but no noise
    quiet = disperse(deck, DescentDispersions(navigation=still))
    case = quiet.dispersions.case(2)
    assert navigation_seed(case) == 0
    first = deck.events[0].number
    assert quiet.edits(case).inputs[(first, "navsd", None)] == 0.0
    assert quiet.edits(case).inputs[(first, "navb", 1)] == case.navigation.bias[0] != 0.0
