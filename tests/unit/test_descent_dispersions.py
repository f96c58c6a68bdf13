"""The descent-dispersion models: their statistics on many draws against the stated
parameters, the seeding of a case, and the configuration that documents every parameter.

Tolerances are four standard errors of the estimate on the number of draws: the standard
error of a mean is s / sqrt(n), of a standard deviation s / sqrt(2 (n - 1)), of a
correlation rho about (1 - rho^2) / sqrt(n), of a proportion sqrt(p (1 - p) / n).
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mplcli.environment.dispersed import (
    STREAMS,
    VEHICLE_SCALES,
    AltitudeGrid,
    DensityDispersion,
    DescentDispersions,
    NavigationDispersion,
    VehicleDispersion,
    WindDispersion,
    case_generator,
    gauss_markov,
    model_values,
    parameters_table,
    parse_descent_dispersions,
)
from mplcli.errors import MplcliError
from mplcli.handoff.dispersions import case_generator as handoff_generator
from mplcli.mission.dispersed import default_config_text, load_descent_dispersions

SEED = 4242
HEIGHTS = AltitudeGrid().nodes
DOCS = Path(__file__).resolve().parents[2] / "docs" / "guide" / "environment.md"


def _index(h: float) -> int:
    return int(np.flatnonzero(HEIGHTS == h)[0])


def _within_mean(samples: np.ndarray, mean: float, sigma: float) -> None:
    n = samples.size
    assert abs(samples.mean() - mean) < 4.0 * sigma / math.sqrt(n)


def _within_std(samples: np.ndarray, sigma: float) -> None:
    n = samples.size
    assert abs(samples.std(ddof=1) - sigma) < 4.0 * sigma / math.sqrt(2.0 * (n - 1))


def _within_corr(a: np.ndarray, b: np.ndarray, rho: float) -> None:
    r = np.corrcoef(a, b)[0, 1]
    assert abs(r - rho) < 4.0 * max(1.0 - rho * rho, 0.05) / math.sqrt(a.size)


# ---- the Gauss-Markov process ----------------------------------------------------------


def test_gauss_markov_has_unit_variance_and_exponential_correlation_on_any_spacing():
    x = np.array([0.0, 50.0, 400.0, 1000.0, 3000.0])
    n = 4000
    z = np.array([gauss_markov(case_generator(SEED, k, "density"), x, 500.0) for k in range(n)])
    for j in range(x.size):
        _within_mean(z[:, j], 0.0, 1.0)
        _within_std(z[:, j], 1.0)
    for i, j in [(0, 1), (1, 2), (0, 3), (2, 3), (3, 4)]:
        _within_corr(z[:, i], z[:, j], math.exp(-(x[j] - x[i]) / 500.0))


def test_gauss_markov_limits_and_bad_input():
    rng = np.random.default_rng(1)
    z = gauss_markov(rng, np.linspace(0.0, 1e4, 11), math.inf)
    assert np.all(z == z[0])  # infinite correlation length: one random constant
    with pytest.raises(MplcliError, match="must be positive"):
        gauss_markov(rng, [0.0, 1.0], 0.0)
    with pytest.raises(MplcliError, match="must increase"):
        gauss_markov(rng, [0.0, 1.0, 1.0], 10.0)


# ---- density ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def density_logs() -> np.ndarray:
    model = DensityDispersion()
    draws = [model.draw(case_generator(SEED, k, "density"), HEIGHTS) for k in range(4000)]
    return np.log(np.array([d.multiplier_at_nodes for d in draws]))


def test_density_sigma_is_mars_grams_envelope():
    model = DensityDispersion()
    assert model.sigma(2500.0) == pytest.approx(0.02)
    assert model.sigma(10000.0) == pytest.approx(0.30 * math.exp(-90.0 / 35.0))
    assert model.sigma(20000.0) == pytest.approx(0.0305, abs=1e-4)
    assert DensityDispersion(scale=0.4).sigma(20000.0) == pytest.approx(0.4 * model.sigma(20000.0))


@pytest.mark.parametrize("h", [2500.0, 10000.0, 17000.0])
def test_density_multiplier_is_lognormal_with_the_stated_sigma(density_logs, h):
    s = math.log1p(float(DensityDispersion().sigma(h)))
    logs = density_logs[:, _index(h)]
    _within_mean(logs, 0.0, s)
    _within_std(logs, s)
    # one standard deviation up is Mars-GRAM's high density 1 + sigma
    p = 1.0 - 0.5 * (1.0 + math.erf(1.0 / math.sqrt(2.0)))
    frac = float(np.mean(logs > s))
    assert abs(frac - p) < 4.0 * math.sqrt(p * (1.0 - p) / logs.size)


@pytest.mark.parametrize("lag", [2000.0, 8000.0, 16000.0])
def test_density_multiplier_correlation_length(density_logs, lag):
    i, j = _index(2500.0), _index(2500.0 + lag)
    _within_corr(density_logs[:, i], density_logs[:, j], math.exp(-lag / 8000.0))


# ---- winds -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def winds():
    model = WindDispersion()
    names = ("wind_north", "wind_east", "gust_north", "gust_east")
    draws = [
        model.draw({s: case_generator(SEED, k, s) for s in names}, HEIGHTS, 2500.0)
        for k in range(3000)
    ]
    return {
        "pn": np.array([d.profile_north_mps for d in draws]),
        "pe": np.array([d.profile_east_mps for d in draws]),
        "gn": np.array([d.gust_north_mps for d in draws]),
        "ge": np.array([d.gust_east_mps for d in draws]),
        "n": np.array([d.north_at_nodes for d in draws]),
    }


def test_wind_sigma_is_mars_grams():
    model = WindDispersion()
    assert model.sigma([2500.0, 7000.0, 13000.0], 2500.0) == pytest.approx([3.75, 2.7, 3.3])
    assert model.gust_sigma([3000.0, 7500.0, 8000.0, 8500.0, 9000.0], 2500.0) == pytest.approx(
        [2.0, 2.0, 1.0, 0.0, 0.0]
    )


@pytest.mark.parametrize("h", [2500.0, 7000.0, 13000.0])
def test_wind_profile_perturbations_have_the_stated_sigma(winds, h):
    sigma = float(WindDispersion().sigma(h, 2500.0))
    for part in ("pn", "pe"):
        _within_mean(winds[part][:, _index(h)], 0.0, sigma)
        _within_std(winds[part][:, _index(h)], sigma)


def test_wind_profile_correlation_length_and_independent_components(winds):
    i, j = _index(3000.0), _index(11000.0)
    _within_corr(winds["pn"][:, i], winds["pn"][:, j], math.exp(-1.0))
    _within_corr(winds["pe"][:, i], winds["pe"][:, j], math.exp(-1.0))
    _within_corr(winds["pn"][:, i], winds["pe"][:, i], 0.0)
    _within_corr(winds["pn"][:, i], winds["gn"][:, i], 0.0)


def test_gusts_have_the_stated_sigma_scale_and_layer(winds):
    at = _index(3000.0)
    for part in ("gn", "ge"):
        _within_mean(winds[part][:, at], 0.0, 2.0)
        _within_std(winds[part][:, at], 2.0)
    _within_std(winds["gn"][:, _index(8000.0)], 1.0)  # half-way through the fade
    assert np.all(winds["gn"][:, _index(8500.0) :] == 0.0)  # above the layer
    # 500 m is the grid node nearest the 533 m scale
    _within_corr(winds["gn"][:, at], winds["gn"][:, _index(3500.0)], math.exp(-500.0 / 533.0))
    _within_corr(winds["gn"][:, at], winds["ge"][:, at], 0.0)
    total = math.hypot(float(WindDispersion().sigma(3000.0, 2500.0)), 2.0)
    _within_std(winds["n"][:, at], total)


def test_wind_profile_reads_between_nodes_and_past_the_ends():
    case = DescentDispersions().case(3)
    north, east = case.wind.at([-500.0, 0.0, 50.0, 100.0, 25000.0])
    nodes = case.wind.north_at_nodes
    assert north[0] == north[1] == nodes[0] and north[-1] == nodes[-1]
    assert north[2] == pytest.approx(0.5 * (nodes[0] + nodes[1]))
    assert east[1] == case.wind.east_at_nodes[0]


# ---- vehicle ---------------------------------------------------------------------------


def test_vehicle_multipliers_are_truncated_normals_with_the_stated_sigma():
    model = VehicleDispersion()
    n = 4000
    draws = [model.draw({s: case_generator(SEED, k, s) for s in VEHICLE_SCALES}) for k in range(n)]
    table = np.array([[getattr(d, s) for s in VEHICLE_SCALES] for d in draws])
    t = model.truncation_sigmas
    phi = math.exp(-t * t / 2.0) / math.sqrt(2.0 * math.pi)
    shrink = math.sqrt(1.0 - 2.0 * t * phi / math.erf(t / math.sqrt(2.0)))  # 0.9866 at 3
    for j, name in enumerate(VEHICLE_SCALES):
        sigma = model.sigma(name)
        column = table[:, j]
        _within_mean(column, 1.0, sigma)
        _within_std(column, sigma * shrink)
        assert np.all(np.abs(column - 1.0) <= t * sigma + 1e-15)
    for a in range(len(VEHICLE_SCALES)):
        for b in range(a):
            _within_corr(table[:, a], table[:, b], 0.0)


# ---- navigation ------------------------------------------------------------------------


def test_navigation_bias_and_noise_have_the_stated_sigmas():
    model = NavigationDispersion()
    biases = np.array([model.draw(SEED, k).bias for k in range(3000)])
    for j in range(6):
        if model.bias_sigma[j] == 0.0:  # the down position: all in the range fraction
            assert not biases[:, j].any()
            continue
        _within_mean(biases[:, j], 0.0, model.bias_sigma[j])
        _within_std(biases[:, j], model.bias_sigma[j])
    errors = model.draw(SEED, 11)
    samples = errors.errors(5000)
    noise = samples - errors.bias
    for j in range(6):
        if model.noise_sigma[j] == 0.0:
            assert not noise[:, j].any()
            continue
        _within_mean(noise[:, j], 0.0, model.noise_sigma[j])
        _within_std(noise[:, j], model.noise_sigma[j])
        _within_corr(noise[:-1, j], noise[1:, j], 0.0)  # white: no memory between samples
    _within_corr(noise[:, 0], noise[:, 1], 0.0)


def test_the_down_error_is_a_fraction_of_the_height():
    model = NavigationDispersion()
    fractions = np.array([model.draw(SEED, k).range_bias for k in range(3000)])
    _within_mean(fractions, 0.0, model.range_bias_fraction)
    _within_std(fractions, model.range_bias_fraction)
    errors = model.draw(SEED, 11)
    assert errors.range_sigma == model.range_noise_fraction == 0.005
    for height in (1000.0, 10.0):
        down = errors.errors(5000, heights=np.full(5000, height))[:, 2]
        _within_mean(down, errors.range_bias * height, model.range_noise_fraction * height)
        _within_std(down, model.range_noise_fraction * height)
    # on the ground (or below it) the radar's error vanishes; the other components are as
    # without heights
    grounded = errors.errors(50, heights=np.full(50, -3.0))
    assert not grounded[:, 2].any()
    np.testing.assert_array_equal(np.delete(grounded, 2, axis=1),
                                  np.delete(errors.errors(50), 2, axis=1))  # fmt: skip


def test_navigation_samples_do_not_depend_on_how_many_are_asked_for():
    errors = DescentDispersions().case(5).navigation
    many = errors.errors(100)
    assert np.array_equal(errors.errors(10), many[:10])
    truth = np.arange(60.0).reshape(10, 6)
    assert np.array_equal(errors.seen(truth), truth + many[:10])
    with pytest.raises(MplcliError, match="shape"):
        errors.seen(np.zeros((3, 4)))


# ---- seeding ---------------------------------------------------------------------------


def _same(a, b) -> bool:
    return (
        np.array_equal(a.density.multiplier_at_nodes, b.density.multiplier_at_nodes)
        and np.array_equal(a.wind.north_at_nodes, b.wind.north_at_nodes)
        and np.array_equal(a.wind.east_at_nodes, b.wind.east_at_nodes)
        and a.vehicle == b.vehicle
        and np.array_equal(a.navigation.errors(4), b.navigation.errors(4))
    )


def test_a_case_depends_only_on_the_seed_and_its_index():
    config = DescentDispersions()
    alone = config.case(7)
    assert _same(alone, config.case(7))
    assert _same(alone, config.cases(0, 12)[7])
    assert _same(alone, config.cases(5, 9)[2])
    assert not _same(alone, config.case(8))
    assert not _same(alone, config.with_seed(18).case(7))
    with pytest.raises(MplcliError, match=">= 0"):
        config.case(-1)


def test_changing_one_model_leaves_the_others_draws_alone():
    base = DescentDispersions()
    wider = dataclasses.replace(base, density=DensityDispersion(sigma_surface=0.05))
    a, b = base.case(4), wider.case(4)
    assert np.array_equal(a.wind.north_at_nodes, b.wind.north_at_nodes)
    assert a.vehicle == b.vehicle
    assert np.array_equal(a.navigation.bias, b.navigation.bias)
    # the same unit process, scaled by the new sigma
    za = np.log(a.density.multiplier_at_nodes) / np.log1p(base.density.sigma(HEIGHTS))
    zb = np.log(b.density.multiplier_at_nodes) / np.log1p(wider.density.sigma(HEIGHTS))
    assert np.allclose(za, zb, rtol=1e-12, atol=1e-12)


def test_streams_are_apart_from_each_other_and_from_the_handoff_monte_carlo():
    firsts = [case_generator(SEED, 3, s).standard_normal() for s in STREAMS]
    assert len(set(firsts)) == len(STREAMS)
    own = case_generator(SEED, 3, STREAMS[0]).standard_normal(4)
    assert not np.array_equal(own, handoff_generator(SEED, 3, 0).standard_normal(4))


def test_the_nominal_case_perturbs_nothing():
    nominal = DescentDispersions().nominal_case()
    assert np.all(nominal.density.multiplier(HEIGHTS) == 1.0)
    assert not np.any(nominal.wind.north_at_nodes) and not np.any(nominal.wind.east_at_nodes)
    assert dataclasses.astuple(nominal.vehicle) == (1.0,) * len(VEHICLE_SCALES)
    assert not np.any(nominal.navigation.errors(3))


# ---- configuration ---------------------------------------------------------------------


def test_the_bundled_configuration_documents_every_parameter_and_is_the_default():
    config = load_descent_dispersions()
    values = model_values(config)
    assert values == model_values(DescentDispersions())
    assert set(config.parameters) == set(values)
    for p in config.parameters.values():
        assert p.reason.strip() and p.source.strip() and p.unit.strip()
    assert config.seed == 17 and config.source.endswith("descent_dispersions.toml")
    assert HEIGHTS[0] == 0.0 and HEIGHTS[-1] == 20000.0 and len(HEIGHTS) == 201


def test_the_environment_guide_holds_the_parameter_table():
    assert parameters_table(load_descent_dispersions()) in DOCS.read_text(encoding="utf-8")


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("[density.scale]", "[density.scael]", "unknown parameter(s) scael"),
        ("[wind.gust_fade_m]", "[wind.gust_fade]", "lacks gust_fade_m"),
        ('reason = "cap on the profile sigma', 'why = "cap on the profile sigma', "unknown key(s)"),
        ('source = "assumption (3 percent at 3 sigma)"\n', "\n", "needs a source"),
        ("value = 0.0415", "value = -0.0415", "must not be negative"),
        ("value = 0.0415", 'value = "wide"', "must be a number"),
        ("value = [0.05, 0.05, 0.05]", "value = [0.05, 0.05]", "three non-negative numbers"),
        ("seed = 17", "seed = -1", "[run] needs seed"),
        ("[grid.step_m]\nvalue = 100.0", "[grid.step_m]\nvalue = 300.0", "must divide"),
        ("[run]", "[run", "invalid TOML"),
        ("[site.surface_m]", "[sites.surface_m]", "unknown table(s) sites"),
    ],
)
def test_bad_configurations_are_errors_naming_the_file(old, new, message):
    text = _edit(default_config_text(), old, new)
    with pytest.raises(MplcliError, match=re.escape(message)) as info:
        parse_descent_dispersions(text, "my.toml")
    assert "my.toml" in str(info.value)


def test_a_missing_configuration_file(tmp_path):
    with pytest.raises(MplcliError, match="config file not found"):
        load_descent_dispersions(tmp_path / "nope.toml")
