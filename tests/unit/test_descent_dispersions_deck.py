"""A dispersed case written into a deck: the ``--set`` forms it uses (multipliers, whole
tables), where each model goes in the MPL deck, and that the overrides, the batch's values
and table pool, and the deck they make are one and the same case."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mplcli.deck import load_deck, parse_text, with_overrides
from mplcli.deck.model import Table
from mplcli.engine import compile_deck
from mplcli.engine.api import values_matrix
from mplcli.engine.program import KERNEL_ARRAYS
from mplcli.environment.dispersed import (
    DescentDispersions,
    NavigationDispersion,
    VehicleDispersion,
    WindDispersion,
)
from mplcli.errors import MplcliError
from mplcli.mission.dispersed import (
    _table_at,
    case_command,
    disperse,
    navigation_seed,
    table_text,
)

MPL = Path(__file__).resolve().parents[2] / "decks" / "mpl.inp"


@pytest.fixture(scope="module")
def deck():
    return load_deck(MPL)


@pytest.fixture(scope="module")
def dispersed(deck):
    return disperse(deck)


# ---- the --set forms -------------------------------------------------------------------


def test_set_takes_table_multipliers_and_whole_tables(deck):
    changed = with_overrides(deck, ["cdm@25=1.05", "table@1='tvc1t', 0, 2900.5"])
    assert changed.event(25).multipliers == {"cdm": 1.05}
    assert changed.events[0].tables["tvc1t"].values == (2900.5,)
    assert compile_deck(changed).value("cdm@25") == 1.05
    assert list(changed.events[0].tables) == list(deck.events[0].tables)  # replaced in place


@pytest.mark.parametrize(
    "table",
    [
        Table("tvc1t", 0, None, None, (), (), (2812.000000000001,), ()),
        Table("vwut", 1, "gdalt", None, (-1.0, 0.0, 1e4), (), (0.1, -2.5e-17, 3.0), (1, 1, 1)),
        Table(
            "cdt",
            2,
            "mach",
            "alpha",
            (0.5, 2.0),
            (-5.0, 5.0),
            ((1.1, 1.2), (1.3, 1.0 / 3.0)),
            (1,) * 8,
        ),
    ],  # fmt: skip
    ids=["constant", "1-D", "2-D"],
)
def test_a_table_survives_its_override_text_bit_for_bit(deck, table):
    changed = with_overrides(deck, [f"table@25={table_text(table)}"])
    assert changed.event(25).tables[table.name] == table


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("table@1='nosuch', 0, 1.0", "unknown table 'nosuch'"),
        ("table@1='vwut', 1, 'gdalt', 3, 1, 1, 1, 0.0, 1.0", "expected 3 points"),
        ("cdm@25='big'", "takes a number"),
        ("cdm@26=1.0", "no event 26"),
    ],
)
def test_bad_table_and_multiplier_overrides_are_errors(deck, override, message):
    with pytest.raises(MplcliError, match=message):
        with_overrides(deck, [override])


# ---- where the models go in the MPL deck -----------------------------------------------


def test_each_model_goes_where_the_mpl_deck_flies_it(deck, dispersed):
    case = dispersed.dispersions.case(3)
    edits = dispersed.edits(case)
    v = case.vehicle
    assert edits.inputs == {
        (1.0, "drgpk", 1): v.parachute_cd,
        (1.0, "wgtsg", None): 372.0 + v.mass * (2176.811 - 372.0),
        (22.0, "wgtsg", None): 372.0 + v.mass * (1937.297 - 372.0),
        (250.0, "wjett", None): v.mass * 276.702,
        **{(1.0, "navb", i + 1): float(case.navigation.bias[i]) for i in range(6)},
        **{(1.0, "navs", i + 1): float(case.navigation.noise_sigma[i]) for i in range(6)},
        (1.0, "navsd", None): float(navigation_seed(case)),
        (1.0, "navr", 1): case.navigation.range_bias,
        (1.0, "navr", 2): case.navigation.range_sigma,
    }
    assert edits.multipliers == {
        (25.0, "cdm"): v.parafoil_cd, (250.0, "cdm"): 1.0,
        (25.0, "clm"): v.parafoil_cl, (250.0, "clm"): 1.0,
    }  # fmt: skip
    assert set(edits.tables) == {(1.0, "denkt"), (1.0, "vwut"), (1.0, "vwvt"), (1.0, "tvc1t")}
    assert edits.tables[(1.0, "tvc1t")].values == (2800.0 * v.thrust,)
    vwut = edits.tables[(1.0, "vwut")]
    x = np.asarray(vwut.x)
    assert {0.0, 1859.0, 8816.0, 20000.0} <= set(x) and x[0] == -1.0 and x[-1] == 20001.0
    mean = _table_at(deck.events[0].tables["vwut"], 0.0, x)
    assert np.array_equal(np.asarray(vwut.values), mean + case.wind.at(x)[0])
    denkt = edits.tables[(1.0, "denkt")]
    assert np.array_equal(np.asarray(denkt.values), case.density.multiplier(np.asarray(denkt.x)))


def test_the_nominal_tables_are_the_decks_own_functions(deck, dispersed):
    edits = dispersed.edits(dispersed.dispersions.nominal_case())
    h = np.linspace(-300.0, 26000.0, 2000)
    h = np.concatenate([h, [1859.0, 4217.0, 8816.0, 13247.2]])
    for name in ("vwut", "vwvt"):
        grid = edits.tables[(1.0, name)]
        # the engine reads both tables the same way: linear, extrapolated past the ends
        assert np.allclose(_table_at(grid, 0.0, h), _table_at(deck.events[0].tables[name], 0.0, h),
                           rtol=0.0, atol=1e-12)  # fmt: skip
    assert set(edits.tables[(1.0, "denkt")].values) == {1.0}
    assert edits.tables[(1.0, "tvc1t")] == dataclasses.replace(
        deck.events[0].tables["tvc1t"], loc=None
    )


def test_a_deck_without_the_tables_gets_them_at_its_first_event():
    block = (
        "l$stab\n  table = 'denkt', 1, 'gdalt', 3, 1, 1, 1,\n"
        "  0.0, 1.0, 30000, 1.0, 130000, 1.0,\n $\n"
    )
    text = MPL.read_text()
    assert block in text
    bare = parse_text(text.replace(block, ""), str(MPL))
    assert "denkt" not in bare.events[0].tables
    edits = disperse(bare).edits(4)
    assert (1.0, "denkt") in edits.tables


def test_a_wind_table_in_another_variable_cannot_take_a_profile(deck):
    timed = with_overrides(deck, ["table@1='vwut', 1, 'time', 2, 1, 1, 1, 0.0, 1.0, 100.0, 2.0"])
    with pytest.raises(MplcliError, match="vwut must be constant or 1-D in gdalt"):
        disperse(timed)


# ---- one case, three ways --------------------------------------------------------------


@pytest.mark.parametrize("index", [0, 9])
def test_the_overrides_the_batch_values_and_pool_are_one_case(deck, dispersed, index):
    by_text = compile_deck(dispersed.case_deck(index))
    by_pool = dispersed.case_program(index)
    for name in KERNEL_ARRAYS:
        assert np.array_equal(by_text.arrays[name], by_pool.arrays[name]), name
    assert by_text.keys == dispersed.program.keys
    row = values_matrix(dispersed.program, dispersed.edits(index).values(), 1)[0]
    assert np.array_equal(by_text.values, row)
    assert not np.array_equal(by_pool.arrays["pool"], dispersed.program.arrays["pool"])


def test_zero_sigmas_give_the_nominal_deck(deck, dispersed):
    quiet = dataclasses.replace(
        dispersed.dispersions,
        density=dataclasses.replace(dispersed.dispersions.density, sigma_surface=0.0,
                                    sigma_100km=0.0),
        wind=WindDispersion(sigma_base_mps=0.0, sigma_per_km_mps=0.0, sigma_near_surface_mps=0.0,
                            gust_sigma_mps=0.0),
        vehicle=VehicleDispersion(0.0, 0.0, 0.0, 0.0, 0.0),
        navigation=NavigationDispersion((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, 0.0),
    )  # fmt: skip
    calm = disperse(deck, quiet)
    nominal = compile_deck(calm.case_deck(calm.dispersions.nominal_case()))
    for k in (0, 5):
        case = compile_deck(calm.case_deck(k))
        assert np.array_equal(case.arrays["pool"], nominal.arrays["pool"])
        assert np.array_equal(case.values, nominal.values)


def test_the_command_that_reflies_a_case(dispersed):
    command = case_command("decks/mpl.inp", dispersed, 2)
    assert command.startswith("mplcli run decks/mpl.inp --set ")
    assert command.count("--set ") == len(dispersed.overrides(2)) == 27
    assert "'table@1='\"'\"'denkt'\"'\"', 1, " in command  # quoted for the shell


def test_a_different_seed_is_a_different_case(deck):
    a = disperse(deck, DescentDispersions(seed=1)).overrides(0)
    b = disperse(deck, DescentDispersions(seed=2)).overrides(0)
    assert a != b and len(a) == len(b)
