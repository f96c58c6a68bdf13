"""Hazard-aware retargeting (#20): the powered descent's reachable footprint and the choice
of the nearest safe spot in it, which is never a hazard nor beyond the footprint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mplcli.environment.geodesy import tangent_point
from mplcli.environment.terrain import LocalGridTerrain
from mplcli.environment.terrain.hazard import LandingEllipse, hazard_map
from mplcli.environment.terrain.synthetic import SyntheticSettings, synthetic_terrain
from mplcli.mission import hazards as H

LAT0, LON0 = -15.8384, 93.8023


@pytest.fixture(scope="module")
def model() -> H.PoweredModel:
    return H.mpl_powered_model()[0]


def _state(model: H.PoweredModel, short_m: float = 400.0, speed: float = 45.0,
           wprop: float = 372.0, alt0: float = 2500.0) -> H.DivertState:  # fmt: skip
    """1,000 m above a target at 2,500 m, ``short_m`` south of it, flying north."""
    lat, lon = tangent_point(-short_m, 0.0, LAT0, LON0, alt0, model.re, model.rp)
    return H.DivertState(float(lat), float(lon), alt0 + 1000.0, speed, 0.0, 50.0, 1666.0, wprop)


def _flat(half: float = 1500.0, spacing: float = 4.0) -> LocalGridTerrain:
    axis = np.arange(-half, half + spacing / 2, spacing)
    return LocalGridTerrain(axis, axis.copy(), np.full((axis.size, axis.size), 2500.0), LAT0,
                            LON0)  # fmt: skip


def test_the_kite_holds_the_target_the_law_flies_to_and_not_a_far_point(model) -> None:
    hmap = hazard_map(_flat())
    fp = H.footprint(model, _state(model), (LAT0, LON0, 2500.0), hmap)
    assert 20.0 < fp.tgo_s < 60.0
    assert fp.in_kite(np.array(0.0), np.array(0.0))
    assert fp.contains(np.array([0.0]), np.array([0.0]))[0]
    assert not fp.contains(np.array([0.0, 5000.0]), np.array([4000.0, 0.0])).any()
    # the kite lies along the track: farther ahead than behind the vehicle
    assert fp.along_max_m > fp.along_mid_m > fp.along_min_m
    assert fp.half_width_m > 0.0


def test_the_kite_s_corners_are_rest_points_of_a_bounded_thrust(model) -> None:
    """The bang-bang stops of :func:`kite` against a direct integration of the same
    accelerations, and a kite symmetric about the vehicle when it hovers."""
    authority = np.full(H.AUTHORITY_STEPS, 3.0)
    near, far, mid, width = H.kite(45.0, authority, 35.0)
    t_push = 0.5 * (35.0 - 45.0 / 3.0)
    t = np.linspace(0.0, 35.0, 350_001)
    a = np.where(t < t_push, 3.0, -3.0)
    v = 45.0 + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert abs(v[-1]) < 1e-3
    assert far == pytest.approx(x[-1], rel=1e-4)
    assert near < mid < far
    still = H.kite(0.0, authority, 35.0)
    assert still[0] == pytest.approx(-still[1])
    assert still[3] == pytest.approx(3.0 * 35.0**2 / 4.0, rel=1e-3)
    assert math.isnan(H.kite(200.0, authority, 35.0)[0])  # cannot stop: no kite


def test_no_propellant_reaches_nothing(model) -> None:
    hmap = hazard_map(_flat())
    fp = H.footprint(model, _state(model, wprop=20.0), (LAT0, LON0, 2500.0), hmap)
    assert fp.budget_n < 0.0
    assert not fp.contains(hmap.north_m[:, None], hmap.east_m[None, :]).any()


@pytest.mark.parametrize("seed", range(3))
def test_the_chosen_target_is_safe_reachable_and_the_nearest_such(model, seed: int) -> None:
    settings = SyntheticSettings(size_m=2400.0, spacing_m=2.0, crater_min_diameter_m=10.0,
                                 crater_max_diameter_m=300.0, crater_density_km2=0.15)  # fmt: skip
    site = synthetic_terrain(settings, seed)
    hmap = hazard_map(site, centre=(LAT0, LON0), half_size_m=600.0)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        short, speed = rng.uniform(100.0, 700.0), rng.uniform(20.0, 55.0)
        wprop = rng.uniform(230.0, 372.0)
        alt0 = float(site.height_above_spheroid_m(np.array(LAT0), np.array(LON0)))
        state = _state(model, short, speed, wprop, alt0)
        target = (LAT0, LON0, alt0)
        pick = H.choose_target(hmap, site, model, state, target)
        fp = H.footprint(model, state, target, hmap)
        reach = fp.contains(hmap.north_m[:, None], hmap.east_m[None, :])
        cand = hmap.safe & reach
        if not pick.found:
            assert not cand.any()
            assert (pick.lat_deg, pick.lon_deg, pick.moved_m) == (LAT0, LON0, 0.0)
            continue
        assert hmap.is_safe(pick.lat_deg, pick.lon_deg)
        assert not hmap.is_hazard(pick.lat_deg, pick.lon_deg)
        pn, pe = (float(v) for v in hmap.offsets(pick.lat_deg, pick.lon_deg))
        assert fp.contains(np.array([pn]), np.array([pe]))[0]
        ii, jj = np.nonzero(cand)
        best = np.hypot(hmap.north_m[ii], hmap.east_m[jj]).min()
        assert pick.moved_m <= best + 1e-6
        # the altitude flown to is the ground's there, the aim offset the move
        ground = float(site.height_above_spheroid_m(np.array(pick.lat_deg),
                                                    np.array(pick.lon_deg)))  # fmt: skip
        assert pick.alt_m == pytest.approx(ground)
        # (the map is in grid metres at height 0, the aim offset in metres at the target)
        assert math.hypot(pick.north_m, pick.east_m) == pytest.approx(pick.moved_m, rel=1e-3)
        assert pick.up_m == pytest.approx(ground - alt0)


def test_retarget_params_set_the_powered_law_s_aim_offset() -> None:
    picks = [H.Retarget(LAT0, LON0, 2500.0, 1.0, 2.0, 3.0, 2.2, True),
             H.Retarget(LAT0, LON0, 2500.0, 0.0, 0.0, 0.0, 0.0, True)]  # fmt: skip
    params = H.retarget_params(picks)
    assert list(params) == ["gpar(15)@250", "gpar(16)@250", "gpar(17)@250"]
    assert params["gpar(15)@250"].tolist() == [1.0, 0.0]
    assert params["gpar(17)@250"].tolist() == [3.0, 0.0]


def test_a_state_s_terrain_is_the_spec_with_its_seed_plus_the_state() -> None:
    assert H.state_terrain("synthetic seed=7 size_m=3000", 5) == "synthetic seed=12 size_m=3000"
    assert H.state_terrain("synthetic size_m=3000", 2) == "synthetic seed=2 size_m=3000"
    with pytest.raises(Exception, match="synthetic"):
        H.state_terrain("flat level=2400", 1)


def test_the_landing_ellipse_holds_its_share_of_a_normal_spread() -> None:
    rng = np.random.default_rng(0)
    pts = rng.multivariate_normal([1.0, -2.0], [[9.0, 3.0], [3.0, 4.0]], 20000)
    ellipse = LandingEllipse.of(pts[:, 0], pts[:, 1])
    assert ellipse.inside(pts[:, 0], pts[:, 1]).mean() == pytest.approx(0.99, abs=0.003)
    major, minor = ellipse.semi_axes_m()
    assert major > minor > 0.0


def test_the_lander_weighs_what_its_deck_leaves_after_the_jettison() -> None:
    _, deck = H.mpl_powered_model()
    # the heat shield's drop sets the weight (wgtsg = 1937.297 N), the jettison takes off
    # the backshell and parafoil (wjett = 276.702 N), the propellant burnt comes off
    assert H.jettison_weight(deck, 372.0) == pytest.approx(1937.297 - 276.702)
    assert H.jettison_weight(deck, 300.0) == pytest.approx(1937.297 - 276.702 - 72.0)
