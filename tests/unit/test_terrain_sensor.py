"""The topography sensor (a radar altimeter over a terrain): the footprint's geometry on
flat and tilted ground, the noise and dropout statistics against their settings, the range
gate, the seeds, and resampling a track on the sensor's clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mplcli.environment.terrain import FlatTerrain, LocalGridTerrain, synthetic_terrain
from mplcli.environment.terrain.sensor import (
    RadarAltimeter,
    ground_heights,
    mean_surface_m,
    measure,
    resample_track,
)
from mplcli.errors import MplcliError

LAT0, LON0 = -15.8, 93.8
EXACT = {"noise_fraction": 0.0, "dropout_probability": 0.0, "rate_hz": None}


def _plane(north_slope: float, east_slope: float, base: float = 2400.0) -> LocalGridTerrain:
    axis = np.linspace(-6000.0, 6000.0, 121)
    heights = base + north_slope * axis[:, None] + east_slope * axis[None, :]
    return LocalGridTerrain(axis, axis, heights, LAT0, LON0)


def _one(altimeter: RadarAltimeter, terrain: LocalGridTerrain | FlatTerrain, gdalt: float,
         lat: float = LAT0, lon: float = LON0) -> float:  # fmt: skip
    return float(measure(altimeter, terrain, [0.0], [lat], [lon], [gdalt]).measured_m[0])


def _edge_minimum(hagl: float, slope: float, radius: float) -> float:
    """The least slant range from a point ``hagl`` above a plane rising ``slope`` per metre
    to the plane's points within ``radius`` (horizontally) of the point below it."""
    x = slope * hagl / (1.0 + slope * slope)  # the foot of the perpendicular, uphill
    if x <= radius:
        return hagl / math.sqrt(1.0 + slope * slope)
    return math.hypot(radius, hagl - slope * radius)


# ---------------------------------------------------------------- the footprint's geometry


@pytest.mark.parametrize("mode", ["first", "mean"])
def test_over_flat_ground_the_footprint_measures_exactly_the_height(mode: str) -> None:
    sensor = RadarAltimeter(return_mode=mode, beam_half_angle_deg=20.0, **EXACT)  # type: ignore[arg-type]
    heights = np.array([3.0, 250.0, 1000.0, 7321.5])
    out = measure(sensor, FlatTerrain(2500.0), np.arange(4.0), np.full(4, LAT0),
                  np.full(4, LON0), 2500.0 + heights)  # fmt: skip
    np.testing.assert_array_equal(out.measured_m, heights)
    np.testing.assert_array_equal(out.hagl_m, heights)
    np.testing.assert_allclose(out.footprint_radius_m, heights * math.tan(math.radians(20.0)))
    assert (out.status == "ok").all() and not out.dropout.any()
    np.testing.assert_array_equal(out.footprint_relief_m, 0.0)


@pytest.mark.parametrize("slopes", [(0.3, 0.0), (0.12, -0.21), (-0.05, 0.02)])
def test_over_a_tilted_plane_the_footprint_mean_is_the_height_below(
    slopes: tuple[float, float],
) -> None:
    terrain = _plane(*slopes)
    sensor = RadarAltimeter(return_mode="mean", beam_half_angle_deg=15.0, **EXACT)  # type: ignore[arg-type]
    for hagl in (40.0, 800.0, 4000.0):
        out = measure(sensor, terrain, [0.0], [LAT0], [LON0], [2400.0 + hagl])
        assert out.hagl_m[0] == pytest.approx(hagl, abs=1e-9)
        assert out.measured_m[0] == pytest.approx(hagl, abs=1e-6)  # the rings are symmetric
        assert out.footprint_relief_m[0] > 0.0


def test_over_a_tilted_plane_the_first_return_is_the_nearest_point_of_the_disc() -> None:
    half_angle = 10.0
    tan = math.tan(math.radians(half_angle))
    sensor = RadarAltimeter(return_mode="first", beam_half_angle_deg=half_angle, **EXACT)  # type: ignore[arg-type]
    hagl = 1000.0
    radius = hagl * tan
    # uphill due north: the pattern has a point on the disc's edge exactly uphill
    steep = 0.3  # the perpendicular's foot (275 m uphill) is outside the 176 m disc
    expected = _edge_minimum(hagl, steep, radius)
    assert expected < hagl * 0.97  # far from the height below
    assert _one(sensor, _plane(steep, 0.0), 2400.0 + hagl) == pytest.approx(expected, abs=1e-3)
    # uphill at another bearing: the nearest point of the outer ring (18 points, 20 deg
    # apart) is at most 10 deg off the uphill direction
    north, east = 0.3, -0.1
    slope = math.hypot(north, east)
    expected = _edge_minimum(hagl, slope, radius)
    got = _one(sensor, _plane(north, east), 2400.0 + hagl)
    bound = slope * radius * (1.0 - math.cos(math.radians(10.0))) + 1e-3
    assert expected - 1e-3 <= got <= expected + bound
    # a gentle plane: the perpendicular's foot is inside the disc; the pattern's nearest
    # point is within a ring step of it
    gentle = 0.05
    expected = _edge_minimum(hagl, gentle, radius)
    assert gentle * hagl / (1 + gentle**2) < radius
    got = _one(sensor, _plane(gentle, 0.0), 2400.0 + hagl)
    step = radius / sensor.rings
    assert expected - 1e-3 <= got <= expected + gentle * step + step**2 / hagl


def test_the_pattern_is_the_centre_and_symmetric_rings() -> None:
    north, east = RadarAltimeter(rings=3).pattern()
    assert north.size == east.size == 1 + 6 + 12 + 18
    assert (north[0], east[0]) == (0.0, 0.0)
    assert abs(north.sum()) < 1e-12 and abs(east.sum()) < 1e-12
    np.testing.assert_allclose(np.hypot(north, east).max(), 1.0)
    assert RadarAltimeter(rings=0).pattern()[0].size == 1


# ---------------------------------------------------------------- noise, dropouts, seeds


def _many(sensor: RadarAltimeter, n: int, seed: int = 5, hagl: float = 1500.0):  # type: ignore[no-untyped-def]
    return measure(sensor, FlatTerrain(2500.0), np.arange(n) * 0.05, np.full(n, LAT0),
                   np.full(n, LON0), np.full(n, 2500.0 + hagl), seed)  # fmt: skip


def test_the_noise_sigma_is_the_setting() -> None:
    n = 40000
    for fraction in (0.01, 0.004):
        sensor = RadarAltimeter(noise_fraction=fraction, dropout_probability=0.0)
        out = _many(sensor, n)
        relative = out.measured_m / out.true_range_m - 1.0
        # the sample sigma's standard error is sigma / sqrt(2 n): 0.35 % of it here
        assert np.std(relative, ddof=1) == pytest.approx(fraction, rel=4.0 / math.sqrt(2 * n))
        assert abs(relative.mean()) < 4.0 * fraction / math.sqrt(n)


def test_the_dropout_rate_is_the_setting() -> None:
    n = 40000
    for p in (0.02, 0.3):
        out = _many(RadarAltimeter(dropout_probability=p), n)
        rate = out.dropout.mean()
        assert abs(rate - p) < 4.0 * math.sqrt(p * (1 - p) / n)
        np.testing.assert_array_equal(np.isnan(out.measured_m), out.dropout)
        assert set(out.status[out.dropout]) == {"dropout"}
    assert not _many(RadarAltimeter(dropout_probability=0.0), 1000).dropout.any()


def test_the_same_seed_gives_the_same_readings_and_another_seed_others() -> None:
    sensor = RadarAltimeter(dropout_probability=0.1)
    a, b, c = _many(sensor, 500, seed=11), _many(sensor, 500, seed=11), _many(sensor, 500, 12)
    np.testing.assert_array_equal(a.measured_m, b.measured_m)
    np.testing.assert_array_equal(a.dropout, b.dropout)
    assert not np.array_equal(a.dropout, c.dropout)
    ok = ~np.isnan(a.measured_m) & ~np.isnan(c.measured_m)
    assert not np.any(a.measured_m[ok] == c.measured_m[ok])
    # a generator works too, and the noise does not depend on the dropout setting
    g1 = _many(sensor, 500, np.random.default_rng(3))  # type: ignore[arg-type]
    g2 = _many(sensor, 500, np.random.default_rng(3))  # type: ignore[arg-type]
    np.testing.assert_array_equal(g1.measured_m, g2.measured_m)
    none = _many(RadarAltimeter(dropout_probability=0.0), 500, seed=11)
    kept = ~a.dropout
    np.testing.assert_array_equal(a.measured_m[kept], none.measured_m[kept])


# ---------------------------------------------------------------- the gate and the ground


def test_out_of_the_gate_and_off_the_ground_there_is_no_reading() -> None:
    sensor = RadarAltimeter(min_range_m=5.0, max_range_m=3000.0, **EXACT)  # type: ignore[arg-type]
    terrain = _plane(0.0, 0.0)
    lat = np.array([LAT0, LAT0, LAT0, LAT0, LAT0 + 1.0])  # the last is 110 km off the grid
    alt = 2400.0 + np.array([4000.0, 2.0, -3.0, 500.0, 500.0])
    out = measure(sensor, terrain, np.arange(5.0), lat, np.full(5, LON0), alt)
    assert list(out.status) == ["above_max_range", "below_min_range", "below_min_range", "ok",
                                "no_ground"]  # fmt: skip
    assert np.isnan(out.measured_m[[0, 1, 2, 4]]).all() and out.measured_m[3] == 500.0
    assert np.isnan(out.ground_m[4]) and np.isnan(out.hagl_m[4])
    assert out.footprint_radius_m[2] == 0.0  # below the ground: no footprint


def test_ground_heights_is_nan_off_a_grid_and_exact_on_it() -> None:
    terrain = _plane(0.01, 0.02)
    lat = np.array([[LAT0, LAT0 + 2.0], [LAT0 - 0.01, LAT0]])
    lon = np.array([[LON0, LON0], [LON0 + 0.01, LON0 + 5.0]])
    h = ground_heights(terrain, lat, lon)
    assert np.isnan(h[0, 1]) and np.isnan(h[1, 1])
    np.testing.assert_allclose(h[[0, 1], [0, 0]], terrain.height_above_spheroid_m(
        lat[[0, 1], [0, 0]], lon[[0, 1], [0, 0]]))  # fmt: skip


def test_the_mean_surface_of_a_terrain() -> None:
    assert mean_surface_m(FlatTerrain(2412.0)) == 2412.0
    assert mean_surface_m(_plane(0.01, 0.0, base=2300.0)) == pytest.approx(2300.0)
    site = synthetic_terrain(seed=3)
    assert mean_surface_m(site) == pytest.approx(float(site.grid.heights_m.mean()))
    assert abs(mean_surface_m(site) - 2500.0) < 20.0  # the datum, give or take the craters


# ---------------------------------------------------------------- the clock, the settings


def test_resample_track_puts_a_track_on_the_sensor_clock() -> None:
    t = np.array([0.0, 1.0, 1.0, 3.0])  # a repeated time, as at an event
    values = {"gdalt": np.array([100.0, 90.0, 90.0, 50.0])}
    clock, out = resample_track(t, values, 2.0)
    np.testing.assert_allclose(clock, np.arange(7) * 0.5)
    np.testing.assert_allclose(out["gdalt"], [100, 95, 90, 80, 70, 60, 50])
    same, kept = resample_track(t, values, None)
    np.testing.assert_array_equal(same, t)
    np.testing.assert_array_equal(kept["gdalt"], values["gdalt"])
    with pytest.raises(MplcliError, match="not decrease"):
        resample_track(t[::-1], values, 2.0)


@pytest.mark.parametrize(
    ("settings", "name"),
    [({"beam_half_angle_deg": 90.0}, "beam_half_angle_deg"),
     ({"noise_fraction": -0.1}, "noise_fraction"),
     ({"min_range_m": 10.0, "max_range_m": 5.0}, "max_range_m"),
     ({"dropout_probability": 1.5}, "dropout_probability"),
     ({"rate_hz": 0.0}, "rate_hz"),
     ({"return_mode": "peak"}, "return_mode"),
     ({"rings": -1}, "rings")],
)  # fmt: skip
def test_bad_settings_are_one_clear_error(settings: dict[str, object], name: str) -> None:
    with pytest.raises(MplcliError, match=f"radar altimeter {name} = "):
        RadarAltimeter(**settings)  # type: ignore[arg-type]
