"""The ground under the vehicle: the terrain height behind the output ``hagl``.

``hagl = gdalt - ground``, the height above the local ground, where ``ground`` is the
terrain's height above the deck's spheroid at the vehicle's ``gdlat``, ``long``.
:func:`.dynamics.derivs` fills it from :data:`.layout.LEVEL_OUTPUTS` up, like the angle
outputs: it is recorded with every row and usable as an event criterion, and the RK4
stages never compute it (no table may read it).

The deck's ``terrain`` input (:mod:`mplcli.environment.terrain.spec`) is compiled by
:func:`pack_terrain` into the settings ``trn...`` (:mod:`.layout`) and, for a grid, its
axes and heights appended to the program's pool. The kinds (``trnkind``):

- :data:`.layout.TRN_ALTREF` (the default: no terrain input, or ``'flat'``): the ground
  is ``altref``, the landing surface the deck already assumes, so ``hagl = gdalt - altref``;
- :data:`.layout.TRN_FLAT` (``'flat level=H'``): the constant ``trnlev``;
- :data:`.layout.TRN_LATLON`: a grid in latitude and east longitude (degrees), bilinear;
  longitudes wrapped into ``[lon_0, lon_0 + 360)``; planetocentric latitudes (a MOLA
  MEGDR window) are converted on the grid's spheroid at the ground's height, as
  :class:`~mplcli.environment.terrain.LatLonGridTerrain` does (one step from height 0);
- :data:`.layout.TRN_LOCAL`: a grid in north/east metres in the tangent plane of a
  centre (:func:`~mplcli.environment.geodesy.tangent_offsets`: the latitude and wrapped
  longitude differences times the radii of curvature at the centre), bilinear (the
  synthetic landing site).

A grid's heights are the terrain's :meth:`~mplcli.environment.terrain.Terrain.height_m`
plus ``trnlev`` (its spheroid offset). The arithmetic is that of the terrain classes,
step for step, so the kernel's ground equals their
:meth:`~mplcli.environment.terrain.Terrain.height_above_spheroid_m` to rounding. Outside
the grid, and where its heights are missing (NaN), the ground and ``hagl`` are NaN: an
event on ``hagl`` cannot fire there.
"""

from __future__ import annotations

import math

import numpy as np

from mplcli._jit import hot
from mplcli.engine.layout import (
    S_ALTREF,
    S_TRNE2,
    S_TRNKE,
    S_TRNKIND,
    S_TRNKN,
    S_TRNLAT0,
    S_TRNLEV,
    S_TRNLON0,
    S_TRNNX,
    S_TRNNY,
    S_TRNPC,
    S_TRNRE,
    S_TRNV,
    S_TRNX,
    S_TRNY,
    TRN_ALTREF,
    TRN_FLAT,
    TRN_LATLON,
    TRN_LOCAL,
)
from mplcli.environment.geodesy import eccentricity_squared, radii_of_curvature
from mplcli.environment.interp import segment
from mplcli.environment.terrain import (
    FlatTerrain,
    LatLonGridTerrain,
    LocalGridTerrain,
    SyntheticTerrain,
    Terrain,
)
from mplcli.errors import MplcliError

_RAD = math.pi / 180.0  # as numpy.radians and math.radians multiply
_DEG = 180.0 / math.pi  # as numpy.degrees multiplies


@hot
def grid_cell(x: float, pool: np.ndarray, off: int, n: int) -> int:
    """The cell ``i`` (0 .. n - 2) of the ascending axis ``pool[off : off + n]`` that holds
    ``x`` (:func:`mplcli.environment.interp.segment`; on a node either neighbour gives the
    same bilinear value), -1 outside the axis or for NaN."""
    if not (pool[off] <= x <= pool[off + n - 1]):
        return -1
    return segment(x, pool, off, n)


@hot
def grid_height(f: np.ndarray, pool: np.ndarray, x: float, y: float) -> float:
    """Bilinear interpolation of the terrain grid in the pool at ``(x, y)`` (the first
    and second axis; heights row by row along the first), NaN outside it."""
    xo = int(f[S_TRNX])
    yo = int(f[S_TRNY])
    ny = int(f[S_TRNNY])
    i = grid_cell(x, pool, xo, int(f[S_TRNNX]))
    j = grid_cell(y, pool, yo, ny)
    if i < 0 or j < 0:
        return math.nan
    x0 = pool[xo + i]
    y0 = pool[yo + j]
    tx = (x - x0) / (pool[xo + i + 1] - x0)
    ty = (y - y0) / (pool[yo + j + 1] - y0)
    k = int(f[S_TRNV]) + i * ny + j
    v00 = pool[k]
    v01 = pool[k + 1]
    v10 = pool[k + ny]
    v11 = pool[k + ny + 1]
    low = v00 + (v10 - v00) * tx
    high = v01 + (v11 - v01) * tx
    return low + (high - low) * ty


@hot
def planetocentric(lat_deg: float, h: float, re: float, e2: float) -> float:
    """The planetocentric latitude (deg) of the point at geodetic ``lat_deg``, height ``h``
    (:func:`~mplcli.environment.terrain.planetocentric_deg`)."""
    phi = lat_deg * _RAD
    s = math.sin(phi)
    n = re / math.sqrt(1.0 - e2 * (s * s))
    z = (n * (1.0 - e2) + h) * s
    p = (n + h) * math.cos(phi)
    return math.atan2(z, p) * _DEG


@hot
def ground_height(f: np.ndarray, pool: np.ndarray, lat_deg: float, lon_deg: float) -> float:
    """The ground's height (m) above the deck's spheroid at geodetic ``lat_deg``, east
    ``lon_deg`` (module docstring); NaN outside a grid."""
    kind = f[S_TRNKIND]
    if kind == TRN_ALTREF:
        return f[S_ALTREF]
    if kind == TRN_FLAT:
        return f[S_TRNLEV]
    offset = f[S_TRNLEV]
    if kind == TRN_LOCAL:
        dlon = lon_deg - f[S_TRNLON0]
        dlon = ((dlon + 180.0) % 360.0 - 180.0) * _RAD
        north = f[S_TRNKN] * ((lat_deg - f[S_TRNLAT0]) * _RAD)
        east = f[S_TRNKE] * dlon
        return grid_height(f, pool, north, east) + offset
    lon0 = pool[int(f[S_TRNY])]
    lon = lon0 + (lon_deg - lon0) % 360.0
    lat = lat_deg
    if f[S_TRNPC] != 0.0:
        re = f[S_TRNRE]
        e2 = f[S_TRNE2]
        h0 = grid_height(f, pool, planetocentric(lat_deg, 0.0, re, e2), lon)
        lat = planetocentric(lat_deg, h0 + offset, re, e2)
    return grid_height(f, pool, lat, lon) + offset


def pack_terrain(terrain: Terrain | None, pool_offset: int) -> tuple[dict[int, float], np.ndarray]:
    """The settings (slot -> value) and the floats to append to a pool of ``pool_offset``
    floats that give the kernel ``terrain`` (None: the flat ground at ``altref``).

    Raises :class:`MplcliError` for a terrain of another class than those of
    :mod:`mplcli.environment.terrain`.
    """
    if terrain is None:
        return {S_TRNKIND: float(TRN_ALTREF)}, np.empty(0)
    if isinstance(terrain, FlatTerrain):
        level = float(terrain.level_m) + float(terrain.spheroid_offset_m)
        return {S_TRNKIND: float(TRN_FLAT), S_TRNLEV: level}, np.empty(0)
    grid: Terrain = terrain.grid if isinstance(terrain, SyntheticTerrain) else terrain
    if isinstance(grid, LatLonGridTerrain):
        first, second = grid.lat_deg, grid.lon_deg
        slots = {
            S_TRNKIND: float(TRN_LATLON),
            S_TRNPC: 1.0 if grid.planetocentric else 0.0,
            S_TRNRE: float(grid.re),
            S_TRNE2: float(eccentricity_squared(grid.re, grid.rp)),
        }
    elif isinstance(grid, LocalGridTerrain):
        first, second = grid.north_m, grid.east_m
        meridian, normal = radii_of_curvature(grid.lat0_deg, grid.re, grid.rp)
        slots = {
            S_TRNKIND: float(TRN_LOCAL),
            S_TRNLAT0: float(grid.lat0_deg),
            S_TRNLON0: float(grid.lon0_deg),
            S_TRNKN: meridian + 0.0,
            S_TRNKE: (normal + 0.0) * math.cos(math.radians(grid.lat0_deg)),
        }
    else:
        raise MplcliError(f"a {type(terrain).__name__} cannot be flown over (no grid)")
    x = np.asarray(first, dtype=np.float64).ravel()
    y = np.asarray(second, dtype=np.float64).ravel()
    heights = np.ascontiguousarray(grid.heights_m, dtype=np.float64).ravel()
    slots.update({
        S_TRNLEV: float(grid.spheroid_offset_m),
        S_TRNX: float(pool_offset), S_TRNNX: float(x.size),
        S_TRNY: float(pool_offset + x.size), S_TRNNY: float(y.size),
        S_TRNV: float(pool_offset + x.size + y.size),
    })  # fmt: skip
    return slots, np.concatenate([x, y, heights])
