"""The hazard map (#20): a terrain with one known crater, the safe set's margin, and the
nearest-safe query, which never returns a hazard or a spot beyond its reach."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mplcli.environment.terrain import LocalGridTerrain
from mplcli.environment.terrain.hazard import HazardMap, HazardSettings, hazard_map
from mplcli.environment.terrain.synthetic import (
    SyntheticSettings,
    crater_profile,
    synthetic_terrain,
)
from mplcli.errors import MplcliError

LAT0, LON0 = -15.8384, 93.8023
SPACING = 2.0
HALF = 200.0
#: the crater: centre (m north, east of the grid's centre), diameter, depth (d/D 0.2)
CN, CE, DIAM, DEPTH = 40.0, -30.0, 60.0, 12.0
RIM = 0.2 * DEPTH


def _axis() -> np.ndarray:
    return np.arange(-HALF, HALF + SPACING / 2, SPACING)


def one_crater(tilt: float = 0.0) -> LocalGridTerrain:
    """A plane at 2,500 m (rising ``tilt`` per metre east) with one fresh crater."""
    north = _axis()
    east = _axis()
    r = np.hypot(north[:, None] - CN, east[None, :] - CE) / (0.5 * DIAM)
    heights = 2500.0 + tilt * east[None, :] + crater_profile(r, DEPTH, RIM)
    return LocalGridTerrain(north, east, heights, LAT0, LON0, source="one crater")


@pytest.fixture(scope="module")
def crater_map() -> HazardMap:
    return hazard_map(one_crater())


def _radius(hmap: HazardMap) -> np.ndarray:
    return np.hypot(hmap.north_m[:, None] - CN, hmap.east_m[None, :] - CE)


def test_the_crater_wall_and_rim_are_hazards_and_the_far_field_is_safe(
    crater_map: HazardMap,
) -> None:
    r = _radius(crater_map)
    radius = 0.5 * DIAM
    # the bowl z = rim - depth (1 - (r/R)^2) is steeper than 15 deg beyond
    # r = tan(15 deg) R^2 / (2 depth); the window's plane averages over +-2 m
    steep = math.tan(math.radians(15.0)) * radius**2 / (2.0 * DEPTH)
    wall = (r > steep + 3.0) & (r < radius - 1.0)
    assert wall.sum() > 400
    assert crater_map.unsafe[wall].all()
    assert (crater_map.slope_deg[wall] > 15.0).all()
    # the rim's kink is rough at the footprint's scale
    rim = np.abs(r - radius) < 1.0
    assert crater_map.unsafe[rim].all()
    assert (crater_map.roughness_m[rim] > 0.35).any()
    # the plane beyond the ejecta (3 radii) is neither steep nor rough, and the nodes a
    # margin and a node clear of every hazard are safe (the map's edge aside)
    edge = HALF - 2.0 * SPACING - crater_map.settings.margin_m
    far = (r > 3.0 * radius + 2.0) & (np.abs(crater_map.north_m)[:, None] < edge)
    far &= np.abs(crater_map.east_m)[None, :] < edge
    assert not crater_map.unsafe[far].any()
    clear = far & (r > 3.0 * radius + crater_map.settings.margin_m + 2.0 * SPACING)
    assert crater_map.safe[clear].all()
    # nothing is hazardous outside the crater and its apron but the map's edge
    inner = (np.abs(crater_map.north_m)[:, None] < HALF - 2.0 * SPACING) & (
        np.abs(crater_map.east_m)[None, :] < HALF - 2.0 * SPACING
    )
    assert not crater_map.unsafe[inner & (r > 3.0 * radius)].any()


def test_the_safe_set_keeps_the_margin_from_every_hazard(crater_map: HazardMap) -> None:
    ii, jj = np.nonzero(crater_map.unsafe)
    hn, he = crater_map.north_m[ii], crater_map.east_m[jj]
    si, sj = np.nonzero(crater_map.safe)
    rng = np.random.default_rng(1)
    pick = rng.choice(si.size, 300, replace=False)
    for k in pick:
        gap = np.hypot(hn - crater_map.north_m[si[k]], he - crater_map.east_m[sj[k]]).min()
        assert gap > crater_map.settings.margin_m
        assert gap == pytest.approx(crater_map.distance_m[si[k], sj[k]], abs=1e-9)


def test_a_tilted_plane_is_a_hazard_above_the_slope_limit_only() -> None:
    for slope_deg, unsafe in ((10.0, False), (20.0, True)):
        north = east = _axis()
        heights = 2500.0 + math.tan(math.radians(slope_deg)) * east[None, :] + 0.0 * north[:, None]
        terrain = LocalGridTerrain(north, east, heights, LAT0, LON0)
        hmap = hazard_map(terrain)
        inner = hmap.unsafe[5:-5, 5:-5]
        assert inner.all() if unsafe else not inner.any()
        assert np.allclose(hmap.slope_deg[5:-5, 5:-5], slope_deg)
        assert np.allclose(hmap.roughness_m[5:-5, 5:-5], 0.0, atol=1e-9)


def test_a_point_on_the_map_is_a_hazard_exactly_where_its_node_is(crater_map: HazardMap) -> None:
    lat, lon = crater_map.point(CN + 20.0, CE)
    assert crater_map.is_hazard(lat, lon)
    assert not crater_map.is_safe(lat, lon)
    lat, lon = crater_map.point(-150.0, 150.0)
    assert not crater_map.is_hazard(lat, lon)
    assert crater_map.is_safe(lat, lon)
    far_lat, far_lon = crater_map.point(5000.0, 0.0)
    assert crater_map.is_hazard(far_lat, far_lon)  # off the map: not known to be safe


def _brute_nearest(hmap: HazardMap, north0: float, east0: float, ok: np.ndarray) -> float:
    cand = hmap.safe & ok
    if not cand.any():
        return math.inf
    ii, jj = np.nonzero(cand)
    return float(np.hypot(hmap.north_m[ii] - north0, hmap.east_m[jj] - east0).min())


@pytest.mark.parametrize("seed", range(4))
def test_nearest_safe_never_returns_a_hazard_or_an_unreachable_spot(seed: int) -> None:
    settings = SyntheticSettings(size_m=600.0, spacing_m=2.0, crater_min_diameter_m=10.0,
                                 crater_max_diameter_m=120.0, crater_density_km2=0.2,
                                 rock_abundance=0.1)  # fmt: skip
    hmap = hazard_map(synthetic_terrain(settings, seed))
    assert 0.2 < hmap.unsafe.mean() < 0.9
    rng = np.random.default_rng(seed)
    nn, ee = np.meshgrid(hmap.north_m, hmap.east_m, indexing="ij")
    for _ in range(12):
        north0, east0 = rng.uniform(-250.0, 250.0, 2)
        lat, lon = hmap.point(north0, east0)
        radius = float(rng.uniform(0.0, 60.0))
        cn, ce = rng.uniform(-250.0, 250.0, 2)
        width = float(rng.uniform(20.0, 200.0))

        def reach(n: np.ndarray, e: np.ndarray, cn: float = cn, ce: float = ce,
                  width: float = width) -> np.ndarray:  # fmt: skip
            return np.asarray(np.hypot(np.asarray(n) - cn, np.asarray(e) - ce) <= width)

        for limit, mask in ((radius, np.hypot(nn - north0, ee - east0) <= radius),
                            (reach, reach(nn, ee))):  # fmt: skip
            spot = hmap.nearest_safe(float(lat), float(lon), limit)
            best = _brute_nearest(hmap, north0, east0, mask)
            if spot is None:
                assert best == math.inf
                continue
            assert hmap.is_safe(spot.lat_deg, spot.lon_deg)
            assert not hmap.is_hazard(spot.lat_deg, spot.lon_deg)
            if callable(limit):
                assert limit(np.array([spot.north_m]), np.array([spot.east_m]))[0]
            else:
                assert spot.distance_m <= limit + 1e-9
            assert spot.distance_m == pytest.approx(
                math.hypot(spot.north_m - north0, spot.east_m - east0), abs=1e-6
            )
            assert spot.distance_m <= best + 1e-6  # the nearest (the point itself, or a node)


def test_a_safe_target_is_kept_where_it_is(crater_map: HazardMap) -> None:
    lat, lon = crater_map.point(-120.0, 130.0)
    spot = crater_map.nearest_safe(float(lat), float(lon), 50.0)
    assert spot is not None and spot.distance_m == 0.0
    assert (spot.lat_deg, spot.lon_deg) == (float(lat), float(lon))


def test_rocks_taller_than_the_clearance_are_hazards() -> None:
    settings = SyntheticSettings(size_m=400.0, spacing_m=2.0, crater_density_km2=0.0,
                                 rock_abundance=0.2, rms_slope_deg=0.5)  # fmt: skip
    site = synthetic_terrain(settings, 3)
    hmap = hazard_map(site)
    tall = site.rocks[site.rocks[:, 3] >= 0.35]
    assert len(tall) > 10
    for rn, re_, _, _ in tall[:50]:
        i = int(np.argmin(np.abs(hmap.north_m - rn)))
        j = int(np.argmin(np.abs(hmap.east_m - re_)))
        assert hmap.rock[i, j] and hmap.unsafe[i, j]
    low = hazard_map(site, HazardSettings(roughness_limit_m=10.0))
    assert not low.rock.any()


BAD = [dict(footprint_m=0.0), dict(slope_limit_deg=90.0), dict(roughness_limit_m=-1.0),
       dict(margin_m=math.nan)]  # fmt: skip


@pytest.mark.parametrize("bad", BAD)
def test_bad_settings_are_refused_by_name(bad: dict[str, float]) -> None:
    with pytest.raises(MplcliError, match=next(iter(bad))):
        HazardSettings(**bad)
