"""Hazard maps at the lander's scale: where a touchdown is unsafe, and the nearest safe
spot to a point (#20).

:func:`hazard_map` reads a terrain on a north/east grid (a local grid's own nodes, such as
the synthetic patch's, or the terrain sampled at ``spacing_m`` around a centre) and marks
each node unsafe when a lander with its footprint centred there would stand on

- a **slope** above ``slope_limit_deg``: the least-squares plane through the grid nodes of
  the footprint (a square window of half-width ``ceil(footprint / 2 / spacing)`` nodes,
  at least one);
- **roughness** above ``roughness_limit_m``: the largest height of a footprint node off
  that plane (a crater's rim, a step);
- a **rock** at least ``roughness_limit_m`` tall whose disc comes within half the footprint
  of the node (a terrain that carries rocks: :class:`~.synthetic.SyntheticTerrain`);
- **no data**: a node whose window leaves the grid or holds a missing height.

Crater walls and rims are hazards through the first two tests, as the slope and the
roughness see them. The *safe set* is the unsafe set grown by ``margin_m``: a node is safe
when no unsafe node lies within ``margin_m`` (the distance transform of the unsafe set,
outside the map counting as unsafe). With ``margin_m`` the navigation's 3-sigma touchdown
error, a point chosen in the safe set stays on safe ground under that error.

:class:`LandingEllipse` and :func:`ellipse_coverage` measure the hazards' share of a
landing ellipse (the 99 % ellipse of a set of touchdowns).

Plain numpy and scipy, SI units, angles in degrees; positions are geodetic latitude and
east longitude (deg), or north/east offsets (m) from the map's centre in its tangent plane
(:func:`mplcli.environment.geodesy.tangent_offsets`, as the local grids use).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from mplcli.environment.geodesy import RE_M, RP_M, tangent_offsets, tangent_point
from mplcli.environment.terrain.grid import LocalGridTerrain, Terrain
from mplcli.environment.terrain.synthetic import SyntheticTerrain
from mplcli.errors import MplcliError

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
#: A reachable set: north and east offsets (m, arrays) from the map's centre -> a mask.
Reachable = Callable[[Array, Array], Mask]


@dataclass(frozen=True)
class HazardSettings:
    """What the lander can stand on, and the margin its navigation needs (the defaults are
    assumptions, argued in ``docs/guide/terrain.md``).

    Parameters
    ----------
    footprint_m
        The lander's footprint: the diameter of the circle through its footpads (m).
    slope_limit_deg
        The steepest ground it may land on, over the footprint (deg).
    roughness_limit_m
        Its ground clearance: the tallest rock or plane residual under it (m).
    margin_m
        The navigation's 3-sigma horizontal touchdown error (m): the unsafe set grows by it.
    """

    footprint_m: float = 4.0
    slope_limit_deg: float = 15.0
    roughness_limit_m: float = 0.35
    margin_m: float = 5.0

    def __post_init__(self) -> None:
        checks = {"footprint_m": (self.footprint_m, 0.0, False),
                  "slope_limit_deg": (self.slope_limit_deg, 0.0, False),
                  "roughness_limit_m": (self.roughness_limit_m, 0.0, False),
                  "margin_m": (self.margin_m, 0.0, True)}  # fmt: skip
        for name, (value, low, closed) in checks.items():
            ok = math.isfinite(value) and (value >= low if closed else value > low)
            if not ok or (name == "slope_limit_deg" and value >= 90.0):
                bound = ">= 0" if closed else "> 0"
                extra = " and < 90" if name == "slope_limit_deg" else ""
                raise MplcliError(f"hazard setting {name} = {value!r}: expected a number "
                                  f"{bound}{extra}")  # fmt: skip


@dataclass(frozen=True)
class SafeSpot:
    """A point picked by :meth:`HazardMap.nearest_safe`: where it is, and how far from
    the query point (m)."""

    lat_deg: float
    lon_deg: float
    north_m: float
    east_m: float
    distance_m: float


@dataclass(frozen=True, eq=False)
class HazardMap:
    """Unsafe and safe nodes on a north/east grid around ``(lat0_deg, lon0_deg)``.

    Arrays are ``(len(north_m), len(east_m))``: ``heights_m`` above the deck's spheroid,
    ``slope_deg`` and ``roughness_m`` over the footprint, ``rock`` (a rock too tall under
    the footprint), ``unsafe`` (any of these, or no data), ``distance_m`` (to the nearest
    unsafe node, the map's outside counting as unsafe) and ``safe`` (``distance_m >
    margin_m``).
    """

    north_m: Array
    east_m: Array
    lat0_deg: float
    lon0_deg: float
    heights_m: Array = field(repr=False)
    slope_deg: Array = field(repr=False)
    roughness_m: Array = field(repr=False)
    rock: Mask = field(repr=False)
    unsafe: Mask = field(repr=False)
    distance_m: Array = field(repr=False)
    settings: HazardSettings
    re: float = RE_M
    rp: float = RP_M

    @property
    def spacing_m(self) -> float:
        return float(self.north_m[1] - self.north_m[0])

    @property
    def safe(self) -> Mask:
        """Nodes at least ``margin_m`` from every unsafe node (and from the map's edge)."""
        return np.asarray(self.distance_m > self.settings.margin_m)

    def offsets(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> tuple[Array, Array]:
        """North and east offsets (m) of points from the map's centre."""
        return tangent_offsets(lat_deg, lon_deg, self.lat0_deg, self.lon0_deg, 0.0,
                               self.re, self.rp)  # fmt: skip

    def point(self, north_m: ArrayLike, east_m: ArrayLike) -> tuple[Array, Array]:
        """Latitude and longitude (deg) of north/east offsets from the map's centre."""
        return tangent_point(north_m, east_m, self.lat0_deg, self.lon0_deg, 0.0,
                             self.re, self.rp)  # fmt: skip

    def _nodes(self, north: Array, east: Array) -> tuple[NDArray[np.intp], NDArray[np.intp],
                                                         Mask]:  # fmt: skip
        h = self.spacing_m
        i = np.rint((north - self.north_m[0]) / h).astype(np.intp)
        j = np.rint((east - self.east_m[0]) / h).astype(np.intp)
        inside = (i >= 0) & (i < self.north_m.size) & (j >= 0) & (j < self.east_m.size)
        inside &= np.isfinite(north) & np.isfinite(east)
        return np.where(inside, i, 0), np.where(inside, j, 0), inside

    def is_hazard(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> Mask:
        """Whether a touchdown at each point is unsafe: its nearest node is (off the map,
        or at a non-finite point: unsafe too)."""
        north, east = self.offsets(lat_deg, lon_deg)
        i, j, inside = self._nodes(np.asarray(north), np.asarray(east))
        return np.asarray(~inside | self.unsafe[i, j])

    def is_safe(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> Mask:
        """Whether each point's nearest node is in the safe set (off the map: no)."""
        north, east = self.offsets(lat_deg, lon_deg)
        i, j, inside = self._nodes(np.asarray(north), np.asarray(east))
        return np.asarray(inside & self.safe[i, j])

    def unsafe_fraction(self, inside: Mask | None = None) -> float:
        """The unsafe share of the map's nodes (of those ``inside`` is true at)."""
        sel = self.unsafe if inside is None else self.unsafe[inside]
        return float(sel.mean()) if sel.size else math.nan

    def nearest_safe(self, lat_deg: float, lon_deg: float,
                     reach: float | Reachable | None = None) -> SafeSpot | None:  # fmt: skip
        """The safe point nearest ``(lat_deg, lon_deg)`` within ``reach``; None if none.

        ``reach`` is a distance (m) from the point, or a function of north/east offsets (m)
        from the map's centre giving which can be reached, or None (anywhere on the map).
        When the point's own nearest node is safe (and the point within reach), the point
        itself is returned, at distance 0; otherwise the nearest safe, reachable node.
        """
        north0, east0 = (float(v) for v in self.offsets(lat_deg, lon_deg))
        limit = math.inf
        test: Reachable | None = None
        if callable(reach):
            test = reach
        elif reach is not None:
            limit = float(reach)
            if not limit >= 0.0:
                raise MplcliError(f"reach {reach!r} m: expected a distance >= 0")
        i0, j0, inside = self._nodes(np.array([north0]), np.array([east0]))
        if inside[0] and self.safe[i0[0], j0[0]]:
            ok = test(np.array([north0]), np.array([east0]))[0] if test else True
            if ok:
                return SafeSpot(float(lat_deg), float(lon_deg), north0, east0, 0.0)
        ii, jj = np.nonzero(self.safe)
        north = self.north_m[ii]
        east = self.east_m[jj]
        dist = np.hypot(north - north0, east - east0)
        keep = dist <= limit
        if test is not None:
            keep &= np.asarray(test(north, east), dtype=bool)
        if not keep.any():
            return None
        k = np.flatnonzero(keep)
        # nearest first; ties by north, then east (a stable, reproducible choice)
        best = k[np.lexsort((east[k], north[k], dist[k]))[0]]
        lat, lon = self.point(north[best], east[best])
        return SafeSpot(float(lat), float(lon), float(north[best]), float(east[best]),
                        float(dist[best]))  # fmt: skip


def _window(spacing_m: float, footprint_m: float) -> int:
    return max(1, math.ceil(0.5 * footprint_m / spacing_m - 1e-9))


def plane_fit(heights_m: Array, spacing_m: float, half: int) -> tuple[Array, Array, Mask]:
    """Slope (deg) and roughness (m) of the least-squares plane through each node's
    ``(2 half + 1)^2`` window, and whether the window is whole (inside the grid, finite).

    On a symmetric window the plane's gradient is ``sum(x z) / sum(x^2)`` per axis and its
    height at the centre the window's mean; the roughness is the largest ``|z - plane|``.
    """
    z = np.asarray(heights_m, dtype=float)
    n1, n2 = z.shape
    size = 2 * half + 1
    offs = np.arange(-half, half + 1, dtype=float)
    whole = np.zeros(z.shape, dtype=bool)
    slope = np.full(z.shape, np.nan)
    rough = np.full(z.shape, np.nan)
    if n1 < size or n2 < size:
        return slope, rough, whole
    core = (slice(half, n1 - half), slice(half, n2 - half))

    def shifted(a: int, b: int) -> Array:
        return z[half + a : n1 - half + a, half + b : n2 - half + b]

    mean = np.zeros((n1 - 2 * half, n2 - 2 * half))
    gn = np.zeros_like(mean)
    ge = np.zeros_like(mean)
    for a in range(-half, half + 1):
        for b in range(-half, half + 1):
            s = shifted(a, b)
            mean += s
            gn += a * s
            ge += b * s
    sxx = float(size * np.sum(offs * offs)) * spacing_m
    mean /= size * size
    gn /= sxx
    ge /= sxx
    worst = np.zeros_like(mean)
    for a in range(-half, half + 1):
        for b in range(-half, half + 1):
            res = np.abs(shifted(a, b) - (mean + gn * (a * spacing_m) + ge * (b * spacing_m)))
            worst = np.fmax(worst, res)
            worst[np.isnan(res)] = np.nan
    slope[core] = np.degrees(np.arctan(np.hypot(gn, ge)))
    rough[core] = worst
    whole[core] = np.isfinite(worst) & np.isfinite(mean)
    return slope, rough, whole


def rock_mask(rocks: Array, north_m: Array, east_m: Array, min_height_m: float,
              clearance_m: float) -> Mask:  # fmt: skip
    """Nodes within ``clearance_m`` of the disc of a rock at least ``min_height_m`` tall
    (``rocks``: north, east, diameter, height, m)."""
    out = np.zeros((north_m.size, east_m.size), dtype=bool)
    if rocks.size == 0:
        return out
    h = float(north_m[1] - north_m[0])
    tall = rocks[rocks[:, 3] >= min_height_m]
    for rn, re_, diam, _ in tall:
        reach = 0.5 * diam + clearance_m
        i0 = max(int(math.ceil((rn - reach - north_m[0]) / h)), 0)
        i1 = min(int(math.floor((rn + reach - north_m[0]) / h)) + 1, north_m.size)
        j0 = max(int(math.ceil((re_ - reach - east_m[0]) / h)), 0)
        j1 = min(int(math.floor((re_ + reach - east_m[0]) / h)) + 1, east_m.size)
        if i1 <= i0 or j1 <= j0:
            continue
        dn = north_m[i0:i1, None] - rn
        de = east_m[None, j0:j1] - re_
        out[i0:i1, j0:j1] |= dn * dn + de * de <= reach * reach
    return out


def hazard_map(
    terrain: Terrain,
    settings: HazardSettings | None = None,
    *,
    centre: tuple[float, float] | None = None,
    half_size_m: float | None = None,
    spacing_m: float | None = None,
) -> HazardMap:
    """The hazard map of ``terrain`` (module docstring).

    Parameters
    ----------
    terrain
        A local grid (the synthetic patch, a north/east ``.npz``) is read at its own nodes,
        centred on its own centre; any other terrain is sampled every ``spacing_m``.
    settings
        The lander's limits and the navigation margin (:class:`HazardSettings`).
    centre
        ``(lat_deg, lon_deg)`` of the map's middle (default: a local grid's centre; needed
        for other terrains).
    half_size_m
        Keep only the square of this half-size around ``centre`` (default: the whole grid;
        needed for other terrains).
    spacing_m
        Node spacing for a terrain that is not a local grid.

    Raises
    ------
    MplcliError
        For a window that holds too few nodes, or a terrain that is not a local grid given
        without ``centre``, ``half_size_m`` and ``spacing_m``.
    """
    settings = settings or HazardSettings()
    grid = terrain.grid if isinstance(terrain, SyntheticTerrain) else terrain
    rocks = terrain.rocks if isinstance(terrain, SyntheticTerrain) else np.zeros((0, 4))
    if isinstance(grid, LocalGridTerrain):
        north = np.asarray(grid.north_m, dtype=float)
        east = np.asarray(grid.east_m, dtype=float)
        spacing = float(north[1] - north[0])
        if not (np.allclose(np.diff(north), spacing) and np.allclose(np.diff(east), spacing)):
            raise MplcliError(f"{grid.source}: a hazard map needs equal, uniform node spacing "
                              "north and east")  # fmt: skip
        heights = np.asarray(grid.heights_m, dtype=float) + grid.spheroid_offset_m
        lat0, lon0, re, rp = grid.lat0_deg, grid.lon0_deg, grid.re, grid.rp
        if centre is not None and half_size_m is not None:
            cn, ce = tangent_offsets(centre[0], centre[1], lat0, lon0, 0.0, re, rp)
            rows = np.flatnonzero(np.abs(north - float(cn)) <= half_size_m)
            cols = np.flatnonzero(np.abs(east - float(ce)) <= half_size_m)
            north, east = north[rows], east[cols]
            heights = heights[np.ix_(rows, cols)] if rows.size and cols.size else heights[:0, :0]
    else:
        if centre is None or half_size_m is None or spacing_m is None:
            raise MplcliError("a hazard map of a terrain that is not a north/east grid needs "
                              "a centre, a half-size and a spacing")  # fmt: skip
        if not spacing_m > 0.0:
            raise MplcliError(f"hazard map spacing {spacing_m!r} m: expected > 0")
        lat0, lon0 = float(centre[0]), float(centre[1])
        re, rp = RE_M, RP_M
        count = int(math.floor(half_size_m / spacing_m))
        north = np.arange(-count, count + 1) * float(spacing_m)
        east = north.copy()
        spacing = float(spacing_m)
        lat, lon = tangent_point(north[:, None], east[None, :], lat0, lon0, 0.0, re, rp)
        heights = np.asarray(terrain.height_above_spheroid_m(lat, lon), dtype=float)
    half = _window(spacing, settings.footprint_m)
    if north.size < 2 * half + 1 or east.size < 2 * half + 1:
        side = 2 * half + 1
        raise MplcliError(f"hazard map: the window holds {north.size} x {east.size} nodes, "
                          f"fewer than the footprint's {side} x {side}")  # fmt: skip
    slope, rough, whole = plane_fit(heights, spacing, half)
    rock = rock_mask(rocks, north, east, settings.roughness_limit_m, 0.5 * settings.footprint_m)
    with np.errstate(invalid="ignore"):
        unsafe = ~whole | (slope > settings.slope_limit_deg)
        unsafe |= rough > settings.roughness_limit_m
    unsafe |= rock
    # distance to the nearest unsafe node, the outside of the map counting as unsafe
    padded = np.pad(~unsafe, 1, constant_values=False)
    distance = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * spacing
    return HazardMap(north, east, float(lat0), float(lon0), heights, slope, rough, rock,
                     np.asarray(unsafe), np.asarray(distance, dtype=float), settings,
                     float(re), float(rp))  # fmt: skip


#: The landing ellipse's probability: the 99 % ellipse of a normal spread (MER's
#: convention for its landing ellipses).
ELLIPSE_PROBABILITY = 0.99


@dataclass(frozen=True)
class LandingEllipse:
    """The ``probability`` ellipse of touchdown offsets (m north, east of their targets):
    mean, covariance, and the Mahalanobis radius ``k = sqrt(-2 ln(1 - p))`` of a normal
    spread."""

    mean: tuple[float, float]
    covariance: tuple[tuple[float, float], tuple[float, float]]
    probability: float = ELLIPSE_PROBABILITY

    @classmethod
    def of(cls, north_m: Array, east_m: Array,
           probability: float = ELLIPSE_PROBABILITY) -> LandingEllipse:  # fmt: skip
        pts = np.column_stack([np.asarray(north_m, float), np.asarray(east_m, float)])
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) < 3:
            raise MplcliError(f"a landing ellipse needs at least 3 touchdowns, got {len(pts)}")
        c = np.cov(pts, rowvar=False)
        mean = pts.mean(axis=0)
        return cls((float(mean[0]), float(mean[1])),
                   ((float(c[0, 0]), float(c[0, 1])), (float(c[1, 0]), float(c[1, 1]))),
                   probability)  # fmt: skip

    @property
    def k(self) -> float:
        return math.sqrt(-2.0 * math.log(1.0 - self.probability))

    def semi_axes_m(self) -> tuple[float, float]:
        """The semi-major and semi-minor axes (m)."""
        w = np.linalg.eigvalsh(np.array(self.covariance))
        return float(self.k * math.sqrt(max(w[1], 0.0))), float(self.k * math.sqrt(max(w[0], 0.0)))

    def inside(self, north_m: Array, east_m: Array) -> NDArray[np.bool_]:
        """Whether offsets (m from the target) lie inside the ellipse."""
        inv = np.linalg.pinv(np.array(self.covariance))
        dn = np.asarray(north_m, float) - self.mean[0]
        de = np.asarray(east_m, float) - self.mean[1]
        d2 = inv[0, 0] * dn * dn + 2.0 * inv[0, 1] * dn * de + inv[1, 1] * de * de
        return np.asarray(d2 <= self.k * self.k)


def ellipse_coverage(hmap: HazardMap, target: tuple[float, float],
                     ellipse: LandingEllipse) -> float:  # fmt: skip
    """The share of ``hmap``'s nodes inside ``ellipse`` (offsets from ``target``, lat and
    lon in deg) that are hazards; NaN if the ellipse holds no node."""
    tn, te = (float(v) for v in hmap.offsets(target[0], target[1]))
    inside = ellipse.inside(hmap.north_m[:, None] - tn, hmap.east_m[None, :] - te)
    return hmap.unsafe_fraction(inside) if inside.any() else math.nan
