"""A radar altimeter over a terrain: the topography sensor (plain numpy, SI units, angles
in degrees).

:class:`RadarAltimeter` holds the sensor's settings; :func:`measure` turns trajectory
samples (time, geodetic latitude, east longitude, height above the deck's spheroid) and a
:class:`~mplcli.environment.terrain.grid.Terrain` into one reading per sample;
:func:`resample_track` puts a recorded trajectory on the sensor's own clock first.

The model, in a 3-DOF flight (the vehicle has no attitude to point a beam with):

- **The beam** is a cone of half-angle ``beam_half_angle_deg`` about the local vertical
  (the spheroid's normal at the vehicle), pointing down. Its footprint is the disc of
  radius ``hagl * tan(half-angle)`` around the point below the vehicle, ``hagl`` the true
  height above the ground there. The disc is sampled on a fixed pattern: the centre and
  ``rings`` rings at ``k / rings`` of the radius holding ``6 k`` points each (37 points for
  3 rings). The points per ring grow with the radius, so every point stands for about the
  same area, and every ring is symmetric about the centre.
- **The return**: ``return_mode = "first"`` (the default) is the leading edge, the slant
  range to the nearest footprint point, ``min sqrt(d^2 + (gdalt - h)^2)`` for a point ``d``
  from the centre with ground height ``h``. That is what an altimeter's range tracker
  locks to, and it never reports more clearance than the nearest ground in the beam: the
  safe reading for a descent. ``"mean"`` is the footprint's centroid along the
  beam's axis: the mean of ``gdalt - h`` over the points, the range a pencil beam's
  energy-weighted return gives over a surface that is smooth at the footprint's scale. Over
  a plane it is the height at the centre, whatever the tilt.
- **Noise**: the range times ``1 + noise_fraction * z``, ``z`` standard normal, one draw
  per sample. The default 1 % (one sigma) reads the MSL terminal descent sensor's
  "better than 2 % range accuracy" as a two-sigma bound (Pollard and Chen 2009, A radar
  terminal descent sensor for the Mars Science Laboratory mission, IEEE Aerospace
  Conference).
- **Gates and dropouts**: a noiseless range outside ``[min_range_m, max_range_m]`` gives
  no reading (status ``below_min_range``, ``above_max_range``; a point of the footprint
  above the vehicle counts as a negative range, below the gate); so does ground that is
  missing under the vehicle (off the grid, a MEGDR gap: ``no_ground``). Any other sample
  is dropped with probability ``dropout_probability`` (``dropout``). A sample without a
  reading is NaN.

The noise and the dropouts draw from two streams spawned from the seed
(:class:`numpy.random.SeedSequence`), one value per sample whether or not it is used, so
the same seed gives the same numbers, and a reading's noise does not depend on the
dropout setting. The footprint is laid out on the tangent plane: the spheroid's fall
below it over the disc, ``d^2 / 2R``, is under 5 cm for footprints under 600 m and is
neglected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mplcli.environment.geodesy import RE_M, RP_M
from mplcli.environment.terrain.grid import FlatTerrain, Terrain, curvature_radii
from mplcli.errors import MplcliError

Array = NDArray[np.float64]

#: The return modes of :attr:`RadarAltimeter.return_mode`.
RETURN_MODES = ("first", "mean")
#: Reading statuses, in the order they take precedence.
STATUSES = ("ok", "no_ground", "below_min_range", "above_max_range", "dropout")

Seed = int | np.random.SeedSequence | np.random.Generator | None


@dataclass(frozen=True)
class RadarAltimeter:
    """The settings of a nadir-pointing radar altimeter (module docstring: the model).

    Parameters
    ----------
    beam_half_angle_deg
        Half-angle of the beam's cone about the local vertical (deg; 0: a line, the
        footprint is the point below). 3 deg: a pencil beam a few degrees wide, as the
        MSL terminal descent sensor's (our choice of the number).
    noise_fraction
        One-sigma range noise as a fraction of the range (1 %: Pollard and Chen 2009's
        better than 2 % taken as two sigma).
    min_range_m, max_range_m
        The range gate (m): 1 m to 10 km, our choice. The MPL deck's handoff is about
        10.7 km above the ground and its engine starts 1 km above it, so the sensor
        acquires early in the parachute descent, as a landing radar would.
    dropout_probability
        Probability that a sample inside the gate gives no reading (2 %, our choice).
    rate_hz
        Readings per second (20 Hz, our choice); None: one reading per trajectory sample.
    return_mode
        ``"first"`` (leading edge: the nearest footprint point) or ``"mean"`` (the
        footprint's mean height along the beam's axis).
    rings
        Rings of the footprint pattern (``1 + 3 rings (rings + 1)`` points).
    """

    beam_half_angle_deg: float = 3.0
    noise_fraction: float = 0.01
    min_range_m: float = 1.0
    max_range_m: float = 10000.0
    dropout_probability: float = 0.02
    rate_hz: float | None = 20.0
    return_mode: str = "first"
    rings: int = 3

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> MplcliError:
            return MplcliError(f"radar altimeter {name} = {getattr(self, name)!r}: expected "
                               f"{expected}")  # fmt: skip

        if not 0.0 <= self.beam_half_angle_deg < 90.0:
            raise bad("beam_half_angle_deg", "an angle in [0, 90) deg")
        if not (math.isfinite(self.noise_fraction) and self.noise_fraction >= 0.0):
            raise bad("noise_fraction", "a fraction >= 0")
        if not (math.isfinite(self.min_range_m) and self.min_range_m >= 0.0):
            raise bad("min_range_m", "a range >= 0 m")
        if not self.max_range_m > self.min_range_m:
            raise bad("max_range_m", f"a range above min_range_m ({self.min_range_m:g} m)")
        if not 0.0 <= self.dropout_probability <= 1.0:
            raise bad("dropout_probability", "a probability in [0, 1]")
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise bad("rate_hz", "a rate > 0 Hz, or None")
        if self.return_mode not in RETURN_MODES:
            raise bad("return_mode", " or ".join(repr(m) for m in RETURN_MODES))
        if isinstance(self.rings, bool) or not isinstance(self.rings, int) or self.rings < 0:
            raise bad("rings", "a whole number >= 0")

    @property
    def tan_half_angle(self) -> float:
        return math.tan(math.radians(self.beam_half_angle_deg))

    def pattern(self) -> tuple[Array, Array]:
        """The footprint pattern: north and east offsets in units of the footprint's radius
        (the centre first, then ring ``k`` of ``6 k`` points at radius ``k / rings``)."""
        north, east = [0.0], [0.0]
        for k in range(1, self.rings + 1):
            angle = 2.0 * np.pi * np.arange(6 * k) / (6 * k)
            north.extend(k / self.rings * np.cos(angle))
            east.extend(k / self.rings * np.sin(angle))
        return np.array(north), np.array(east)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class AltimeterReadings:
    """One reading per sample (arrays of one length; module docstring for the model).

    ``ground_m`` is the terrain's height above the deck's spheroid below the vehicle,
    ``hagl_m`` the true height above it (``gdalt - ground_m``), ``footprint_radius_m`` the
    disc's radius, ``true_range_m`` the noiseless range the beam returns, ``measured_m``
    that with noise (NaN without a reading), ``dropout`` the dropout draw, ``status`` why a
    sample has no reading (:data:`STATUSES`), ``footprint_relief_m`` the spread (max - min)
    of the ground heights over the footprint.
    """

    time: Array
    gdlat: Array
    long: Array
    gdalt: Array
    ground_m: Array
    hagl_m: Array
    footprint_radius_m: Array
    footprint_relief_m: Array
    true_range_m: Array
    measured_m: Array
    dropout: NDArray[np.bool_]
    status: NDArray[np.str_]

    def columns(self) -> dict[str, np.ndarray]:
        """The readings as named columns."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _streams(seed: Seed) -> tuple[np.random.Generator, np.random.Generator]:
    """The noise and dropout streams spawned from ``seed``."""
    if isinstance(seed, np.random.Generator):
        noise, drop = seed.spawn(2)
        return noise, drop
    sequence = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    a, b = sequence.spawn(2)
    return np.random.default_rng(a), np.random.default_rng(b)


def ground_heights(terrain: Terrain, lat_deg: ArrayLike, lon_deg: ArrayLike) -> Array:
    """The terrain's height above the deck's spheroid at broadcast points; NaN where the
    terrain has none (off a grid, where a grid's heights are missing)."""
    lat, lon = np.broadcast_arrays(np.asarray(lat_deg, float), np.asarray(lon_deg, float))
    flat_lat, flat_lon = lat.ravel(), lon.ravel()
    out = np.full(flat_lat.shape, np.nan)

    def fill(lo: int, hi: int) -> None:
        # A grid refuses a whole call for one point off it: halve the span until the
        # points that are off it stand alone.
        try:
            out[lo:hi] = terrain.height_above_spheroid_m(flat_lat[lo:hi], flat_lon[lo:hi])
        except MplcliError:
            if hi - lo > 1:
                mid = (lo + hi) // 2
                fill(lo, mid)
                fill(mid, hi)

    if out.size:
        fill(0, out.size)
    return out.reshape(lat.shape)


def mean_surface_m(terrain: Terrain) -> float:
    """The terrain's mean surface, the level Figure-21-style deviations are measured from:
    the mean of a grid's node heights above the deck's spheroid (the synthetic patch's is
    near its ``datum_m``), a flat terrain's level. Raises :class:`MplcliError` for a
    terrain without either."""
    if isinstance(terrain, FlatTerrain):
        return float(terrain.level_m)
    grid = getattr(terrain, "grid", terrain)
    heights = getattr(grid, "heights_m", None)
    if heights is None:
        raise MplcliError(f"{type(terrain).__name__} has no grid to average: give its mean "
                          "surface height")  # fmt: skip
    values = np.asarray(heights, dtype=float)
    if not np.isfinite(values).any():
        raise MplcliError(f"{getattr(grid, 'source', 'the grid')}: no finite heights")
    return float(np.nanmean(values)) + float(getattr(grid, "spheroid_offset_m", 0.0))


def resample_track(
    time: ArrayLike, columns: dict[str, ArrayLike], rate_hz: float | None
) -> tuple[Array, dict[str, Array]]:
    """A trajectory's ``columns`` on the sensor's clock: every ``1 / rate_hz`` s from its
    first time to its last, linearly interpolated (None: the samples as given). The times
    must not decrease (repeated times, as at events, are fine)."""
    t = np.asarray(time, dtype=float)
    values = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
    if rate_hz is None or t.size == 0:
        return t, values
    if np.any(np.diff(t) < 0.0) or not np.isfinite(t).all():
        raise MplcliError("trajectory times must be finite and not decrease")
    count = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    clock = t[0] + np.arange(count) / rate_hz
    return clock, {k: np.interp(clock, t, v) for k, v in values.items()}


def measure(
    altimeter: RadarAltimeter,
    terrain: Terrain,
    time: ArrayLike,
    gdlat: ArrayLike,
    long: ArrayLike,
    gdalt: ArrayLike,
    seed: Seed = 0,
    re: float = RE_M,
    rp: float = RP_M,
) -> AltimeterReadings:
    """The altimeter's readings at trajectory samples (one per sample, as given: see
    :func:`resample_track` for the sensor's clock).

    Parameters
    ----------
    altimeter
        The sensor's settings.
    terrain
        The ground (heights above the deck's spheroid ``re``, ``rp``).
    time, gdlat, long, gdalt
        The samples: s, geodetic deg, east deg, m above the spheroid (one length).
    seed
        Seeds the noise and the dropouts (an integer, a ``SeedSequence`` or a
        ``Generator``); the same seed gives the same readings.
    """
    t, lat, lon, alt = (np.asarray(a, dtype=float).ravel() for a in (time, gdlat, long, gdalt))
    if not t.size == lat.size == lon.size == alt.size:
        raise MplcliError("time, gdlat, long and gdalt must have one length")
    ground = ground_heights(terrain, lat, lon)
    hagl = alt - ground
    radius = np.maximum(np.nan_to_num(hagl, nan=0.0), 0.0) * altimeter.tan_half_angle
    unit_n, unit_e = altimeter.pattern()
    d_north = radius[:, None] * unit_n[None, :]
    d_east = radius[:, None] * unit_e[None, :]
    meridian, normal = curvature_radii(lat, re, rp)
    p_lat = lat[:, None] + np.degrees(d_north / meridian[:, None])
    p_lon = lon[:, None] + np.degrees(d_east / (normal * np.cos(np.radians(lat)))[:, None])
    heights = ground_heights(terrain, p_lat, p_lon)
    heights[:, 0] = ground  # the centre is the point below, exactly
    clearance = alt[:, None] - heights
    if altimeter.return_mode == "first":
        distance = np.hypot(d_north, d_east)
        # signed: ground above the vehicle anywhere in the beam gives a negative range,
        # which the range gate refuses
        true_range = (np.sign(clearance) * np.sqrt(distance**2 + clearance**2)).min(axis=1)
    else:
        true_range = clearance.mean(axis=1)
    has_ground = np.isfinite(heights).all(axis=1)
    true_range = np.where(has_ground, true_range, np.nan)
    relief = np.where(has_ground, heights.max(axis=1) - heights.min(axis=1), np.nan)

    noise_rng, drop_rng = _streams(seed)
    z = noise_rng.standard_normal(t.size)
    dropout = drop_rng.random(t.size) < altimeter.dropout_probability
    status = np.full(t.size, "ok", dtype="<U15")
    status[dropout] = "dropout"
    status[true_range > altimeter.max_range_m] = "above_max_range"
    status[true_range < altimeter.min_range_m] = "below_min_range"
    status[~has_ground] = "no_ground"
    measured = np.where(status == "ok", true_range * (1.0 + altimeter.noise_fraction * z), np.nan)
    return AltimeterReadings(
        time=t, gdlat=lat, long=lon, gdalt=alt, ground_m=ground, hagl_m=hagl,
        footprint_radius_m=np.where(np.isfinite(hagl), radius, np.nan),
        footprint_relief_m=relief, true_range_m=true_range, measured_m=measured,
        dropout=dropout, status=status,
    )  # fmt: skip
