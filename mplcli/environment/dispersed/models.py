"""The descent-dispersion models: the Gauss-Markov process, the altitude grid, and the
density, wind, vehicle and navigation models with what each draws (see the package
docstring, :mod:`mplcli.environment.dispersed`). Plain numpy, SI units, no I/O."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mplcli._jit import hot
from mplcli.errors import MplcliError

Array = NDArray[np.float64]

STREAMS: tuple[str, ...] = (
    "density", "wind_north", "wind_east", "gust_north", "gust_east",
    "parachute_cd", "parafoil_cd", "parafoil_cl", "mass", "thrust",
    "navigation_bias", "navigation_noise", "navigation_range",
)  # fmt: skip
#: First element of every spawn key: keeps these streams apart from other users of the same
#: seed (the handoff Monte Carlo spawns ``(case, stream)``).
SPAWN_DOMAIN = 17
#: The vehicle multipliers, in :class:`VehicleScales` order.
VEHICLE_SCALES = ("parachute_cd", "parafoil_cd", "parafoil_cl", "mass", "thrust")
_MAX_REDRAWS = 1000


def case_generator(seed: int, case: int, stream: str) -> np.random.Generator:
    """The generator of one model (``stream``, a name of :data:`STREAMS`) of case ``case``."""
    key = (SPAWN_DOMAIN, int(case), STREAMS.index(stream))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed), spawn_key=key)))


def gauss_markov(rng: np.random.Generator, x: ArrayLike, scale: float) -> Array:
    """A unit-variance first-order Gauss-Markov process sampled at increasing ``x``.

    The exact discretization of an Ornstein-Uhlenbeck process: ``z[0] ~ N(0, 1)`` and
    ``z[i] = r z[i-1] + sqrt(1 - r^2) e[i]`` with ``r = exp(-(x[i] - x[i-1]) / scale)``, so
    ``corr(z(x), z(x + d)) = exp(-d / scale)``, the spectrum is first order, and every
    sample is ``N(0, 1)``. ``scale = inf`` gives one random constant.

    Raises
    ------
    MplcliError
        For a non-positive ``scale`` or ``x`` that does not increase.
    """
    xs = np.asarray(x, dtype=float)
    if not scale > 0.0:
        raise MplcliError(f"a Gauss-Markov correlation length must be positive, not {scale!r}")
    dx = np.diff(xs)
    if np.any(dx <= 0.0):
        raise MplcliError("Gauss-Markov sample points must increase")
    z = rng.standard_normal(xs.size)
    rho = np.exp(-dx / scale)
    gain = np.sqrt(-np.expm1(-2.0 * dx / scale))  # sqrt(1 - rho^2), exact for small steps
    _markov_recursion(z, rho, gain)
    return z


@hot
def _markov_recursion(z: np.ndarray, rho: np.ndarray, gain: np.ndarray) -> None:
    """In place: ``z[i] = rho[i-1] z[i-1] + gain[i-1] z[i]`` for ``i >= 1``."""
    for i in range(1, z.shape[0]):
        z[i] = rho[i - 1] * z[i - 1] + gain[i - 1] * z[i]


def _truncated_scale(rng: np.random.Generator, sigma: float, limit: float) -> float:
    """``1 + sigma t``, ``t ~ N(0, 1)`` redrawn while ``|t| > limit``."""
    for _ in range(_MAX_REDRAWS):
        t = float(rng.standard_normal())
        if abs(t) <= limit:
            return 1.0 + sigma * t
    raise MplcliError(f"no draw within {limit} sigma")  # pragma: no cover - limit >= 1


@dataclass(frozen=True)
class AltitudeGrid:
    """The altitudes (m, ``gdalt``) at which the profiles are drawn: ``bottom_m`` to
    ``top_m`` every ``step_m``.

    The step must resolve the shortest correlation length (the gusts'): linear
    interpolation between nodes ``step`` apart keeps ``(1 + r) / 2`` of the variance
    half-way between them, ``r = exp(-step / L)`` (0.91 for 100 m and 533 m).
    """

    bottom_m: float = 0.0
    top_m: float = 20000.0
    step_m: float = 100.0

    def __post_init__(self) -> None:
        if not (self.step_m > 0.0 and self.top_m > self.bottom_m):
            raise MplcliError("the altitude grid needs step_m > 0 and top_m > bottom_m")
        count = (self.top_m - self.bottom_m) / self.step_m
        if abs(count - round(count)) > 1e-9 * max(1.0, count):
            raise MplcliError("the altitude grid's step_m must divide top_m - bottom_m")

    @property
    def nodes(self) -> Array:
        """The grid altitudes (m), ascending."""
        count = round((self.top_m - self.bottom_m) / self.step_m)
        return self.bottom_m + self.step_m * np.arange(count + 1, dtype=float)


@dataclass(frozen=True)
class DensityDispersion:
    """Density: ``rho = rho_deck(h) k(h)``, ``k(h) = exp(ln(1 + sigma(h)) z(h))``.

    ``z`` is a unit first-order Gauss-Markov process in altitude with correlation length
    ``correlation_m``; ``sigma(h) = scale max(sigma_surface, sigma_100km exp((h - 100 km) /
    sigma_scale_height_m))``. ``k`` is log-normal with median 1: ``1 + sigma`` one standard
    deviation up and ``1 / (1 + sigma)`` one down, Mars-GRAM's high and low densities.

    Defaults are Mars-GRAM 2021's random perturbation model (NASA MSFC GRAM Suite,
    ``MarsAtmosphere::getPerturbationFactors`` and ``getScaleParameters``): 2 % near the
    surface, ``0.30 exp((h - 100 km) / 35 km)`` aloft (2.3 % at 10 km, 3.0 % at 20 km),
    correlated over an 8 km vertical scale; ``scale`` is its ``rpscale`` (1; Justh and
    Justus 2007 found 0.4 closer to the TES and mesoscale variability at the MSL sites).
    """

    sigma_surface: float = 0.02
    sigma_100km: float = 0.30
    sigma_scale_height_m: float = 35000.0
    correlation_m: float = 8000.0
    scale: float = 1.0

    def sigma(self, h_m: ArrayLike) -> Array:
        """The fractional one-sigma density perturbation at altitudes ``h_m``."""
        h = np.asarray(h_m, dtype=float)
        aloft = self.sigma_100km * np.exp((h - 100000.0) / self.sigma_scale_height_m)
        return np.asarray(self.scale * np.maximum(self.sigma_surface, aloft))

    def draw(self, rng: np.random.Generator, heights_m: ArrayLike) -> DensityProfile:
        """One realization at the altitudes ``heights_m``."""
        h = np.asarray(heights_m, dtype=float)
        z = gauss_markov(rng, h, self.correlation_m)
        return DensityProfile(h, np.exp(np.log1p(self.sigma(h)) * z))


@dataclass(frozen=True, eq=False)
class DensityProfile:
    """A drawn density multiplier ``multiplier_at_nodes`` at the altitudes ``heights_m``."""

    heights_m: Array
    multiplier_at_nodes: Array

    def multiplier(self, h_m: ArrayLike) -> Array:
        """The multiplier at ``h_m``: linear between nodes, constant past the ends."""
        h = np.asarray(h_m, dtype=float)
        return np.asarray(np.interp(h, self.heights_m, self.multiplier_at_nodes))


@dataclass(frozen=True)
class WindDispersion:
    """Winds: the deck's mean wind plus, per component (north, east, independent), a
    profile ``sigma(h) z(h)`` and gusts ``gust_sigma(h) g(h)``.

    ``z`` is a unit first-order Gauss-Markov process in altitude with correlation length
    ``correlation_m``; ``sigma(h) = scale min(sigma_max_mps, sigma_base_mps +
    sigma_per_km_mps h / 1 km + sigma_near_surface_mps (1 - z_s / near_surface_depth_m))``,
    the last term only within ``near_surface_depth_m`` of the surface (``z_s`` the height
    above it). Defaults: Mars-GRAM 2021's wind perturbations
    (``MarsAtmosphere::getWindDeviations``: ``2 + 0.1 h_km`` m/s, plus up to 1.5 m/s within
    4.5 km of the surface, at most 25 m/s; the same 8 km vertical scale as the density);
    ``scale`` is its ``rwscale``.

    ``g`` is a unit first-order Gauss-Markov process in altitude with scale ``gust_scale_m``:
    the Dryden longitudinal spectrum ``sigma^2 (2 L / pi) / (1 + (L Omega)^2)`` (MIL-F-8785C,
    whose scale length at altitude is 1750 ft, 533 m), frozen in the air and met along the
    descent. ``gust_sigma(h)`` is ``gust_sigma_mps`` up to ``gust_top_m`` above the surface,
    fading linearly to 0 over ``gust_fade_m``: the convective boundary layer (Rafkin and
    Michaels 2003 find 10 m/s updrafts up to 5 km at mid-afternoon). The 2 m/s intensity is
    an assumption within the < 8 m/s winds inferred at most landers' descents (Paton et al.
    2018).
    """

    sigma_base_mps: float = 2.0
    sigma_per_km_mps: float = 0.1
    sigma_near_surface_mps: float = 1.5
    near_surface_depth_m: float = 4500.0
    sigma_max_mps: float = 25.0
    correlation_m: float = 8000.0
    scale: float = 1.0
    gust_sigma_mps: float = 2.0
    gust_scale_m: float = 533.0
    gust_top_m: float = 5000.0
    gust_fade_m: float = 1000.0

    def sigma(self, h_m: ArrayLike, surface_m: float) -> Array:
        """The one-sigma profile perturbation (m/s, each component) at altitudes ``h_m``."""
        h = np.asarray(h_m, dtype=float)
        above = np.clip(h - surface_m, 0.0, self.near_surface_depth_m)
        near = self.sigma_near_surface_mps * (1.0 - above / self.near_surface_depth_m)
        raw = self.sigma_base_mps + self.sigma_per_km_mps * h / 1000.0 + near
        return np.asarray(self.scale * np.minimum(self.sigma_max_mps, raw))

    def gust_sigma(self, h_m: ArrayLike, surface_m: float) -> Array:
        """The one-sigma gust (m/s, each component) at altitudes ``h_m``."""
        h = np.asarray(h_m, dtype=float)
        over = h - surface_m - self.gust_top_m
        if self.gust_fade_m > 0.0:
            fade = np.clip(1.0 - over / self.gust_fade_m, 0.0, 1.0)
        else:
            fade = (over <= 0.0).astype(float)
        return np.asarray(self.gust_sigma_mps * fade)

    def draw(
        self, rngs: Mapping[str, np.random.Generator], heights_m: ArrayLike, surface_m: float
    ) -> WindProfile:
        """One realization at ``heights_m``; ``rngs`` holds the generators of the streams
        ``wind_north``, ``wind_east``, ``gust_north`` and ``gust_east``."""
        h = np.asarray(heights_m, dtype=float)
        sigma = self.sigma(h, surface_m)
        gust = self.gust_sigma(h, surface_m)
        parts = [
            sigma * gauss_markov(rngs["wind_north"], h, self.correlation_m),
            sigma * gauss_markov(rngs["wind_east"], h, self.correlation_m),
            gust * gauss_markov(rngs["gust_north"], h, self.gust_scale_m),
            gust * gauss_markov(rngs["gust_east"], h, self.gust_scale_m),
        ]
        return WindProfile(h, *parts)


@dataclass(frozen=True, eq=False)
class WindProfile:
    """A drawn wind perturbation at the altitudes ``heights_m`` (m/s): the profile and gust
    parts of the north and east components."""

    heights_m: Array
    profile_north_mps: Array
    profile_east_mps: Array
    gust_north_mps: Array
    gust_east_mps: Array

    @property
    def north_at_nodes(self) -> Array:
        """The north perturbation at the nodes (profile plus gusts)."""
        return self.profile_north_mps + self.gust_north_mps

    @property
    def east_at_nodes(self) -> Array:
        """The east perturbation at the nodes (profile plus gusts)."""
        return self.profile_east_mps + self.gust_east_mps

    def at(self, h_m: ArrayLike) -> tuple[Array, Array]:
        """``(north, east)`` perturbations at ``h_m``: linear between nodes, constant past
        the ends (added to the deck's mean wind there)."""
        h = np.asarray(h_m, dtype=float)
        north = np.interp(h, self.heights_m, self.north_at_nodes)
        east = np.interp(h, self.heights_m, self.east_at_nodes)
        return np.asarray(north), np.asarray(east)


@dataclass(frozen=True)
class VehicleDispersion:
    """Canopy and vehicle: multipliers ``1 + sigma t``, ``t ~ N(0, 1)`` truncated at
    ``truncation_sigmas``, one stream each.

    - ``parachute_cd_sigma``: the ballistic chute's drag (the deck's ``drgpk(1)``). 4.15 %:
      the Mars Pathfinder disk-gap-band chute's flight-reconstructed drag coefficient, 0.4133
      with a 3-sigma uncertainty of 0.0514 (Desai, Schofield and Lisano 2003; Verges and
      Braun), the 0.41 the seed's deck flies.
    - ``parafoil_cd_sigma``, ``parafoil_cl_sigma``: the parafoil's drag and lift (``cdm``
      and ``clm`` while it flies); the same relative uncertainty, independent (an
      assumption: no Mars parafoil has flown).
    - ``mass_sigma``: the dry mass (propellant is loaded to a known weight); 0.3 %, the
      handoff Monte Carlo's mass knowledge (``mplcli/data/dispersions.toml``).
    - ``thrust_sigma``: the engine's thrust level at a commanded throttle (``tvc1t``); 1 %,
      an assumption (3 % at 3 sigma).
    """

    parachute_cd_sigma: float = 0.0415
    parafoil_cd_sigma: float = 0.0415
    parafoil_cl_sigma: float = 0.0415
    mass_sigma: float = 0.003
    thrust_sigma: float = 0.01
    truncation_sigmas: float = 3.0

    def sigma(self, name: str) -> float:
        """The relative one-sigma of the multiplier ``name`` (a :data:`VEHICLE_SCALES` name)."""
        return float(getattr(self, f"{name}_sigma"))

    def draw(self, rngs: Mapping[str, np.random.Generator]) -> VehicleScales:
        """One realization; ``rngs`` holds a generator per :data:`VEHICLE_SCALES` name."""
        values = {
            name: _truncated_scale(rngs[name], self.sigma(name), self.truncation_sigmas)
            for name in VEHICLE_SCALES
        }
        return VehicleScales(**values)


@dataclass(frozen=True)
class VehicleScales:
    """A drawn vehicle: multipliers on the nominal values (1 is nominal)."""

    parachute_cd: float = 1.0
    parafoil_cd: float = 1.0
    parafoil_cl: float = 1.0
    mass: float = 1.0
    thrust: float = 1.0


def _triple(value: float | Sequence[float], what: str) -> tuple[float, float, float]:
    items = [value] * 3 if isinstance(value, int | float) else list(value)
    if len(items) != 3 or not all(isinstance(v, int | float) and v >= 0 for v in items):
        raise MplcliError(f"{what}: expected three non-negative numbers (north, east, down)")
    return (float(items[0]), float(items[1]), float(items[2]))


@dataclass(frozen=True)
class NavigationDispersion:
    """Navigation: what the guidance sees is the truth plus a bias (drawn once per case)
    plus white noise (drawn per sample), on the north/east/down position (m) and velocity
    (m/s) components; one-sigma values per axis.

    The down position is ranged by a radar, whose error is a fraction of the range:
    ``range_bias_fraction`` (one sigma, drawn once per case) and ``range_noise_fraction``
    (per sample) of the height above the landing surface, added to the down components of
    the bias and noise (the engine's ``navr``).

    Defaults argue a terrain-relative-navigation-class lander: position bias 13.3 m per
    horizontal axis (the Mars 2020 Lander Vision System met a 40 m position requirement,
    taken as 3 sigma; IMU dead reckoning from entry alone is off by up to 3.2 km), 5 m
    position noise per fix horizontally; down, 1 % of the height as bias and 0.5 % as noise
    (the MSL terminal descent sensor: better than 2 % of range; 10 m and 5 m at the 1,000 m
    engine start), nothing constant; velocity 0.05 m/s bias and 0.1 m/s noise (the same
    sensor's decimetre-per-second accuracy).
    """

    position_bias_m: tuple[float, float, float] = (13.3, 13.3, 0.0)
    velocity_bias_mps: tuple[float, float, float] = (0.05, 0.05, 0.05)
    position_noise_m: tuple[float, float, float] = (5.0, 5.0, 0.0)
    velocity_noise_mps: tuple[float, float, float] = (0.1, 0.1, 0.1)
    range_bias_fraction: float = 0.01
    range_noise_fraction: float = 0.005

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name.startswith("range_"):
                value = getattr(self, f.name)
                if not isinstance(value, int | float) or not 0.0 <= value < 1.0:
                    raise MplcliError(f"{f.name}: expected a fraction in [0, 1), got {value!r}")
                object.__setattr__(self, f.name, float(value))
            else:
                object.__setattr__(self, f.name, _triple(getattr(self, f.name), f.name))

    @property
    def bias_sigma(self) -> Array:
        """One-sigma bias of ``(north, east, down, v_north, v_east, v_down)``."""
        return np.array([*self.position_bias_m, *self.velocity_bias_mps])

    @property
    def noise_sigma(self) -> Array:
        """One-sigma white noise of the same six components."""
        return np.array([*self.position_noise_m, *self.velocity_noise_mps])

    def draw(self, seed: int, case: int) -> NavigationErrors:
        """Case ``case``'s navigation errors (its bias drawn now, its noise on demand)."""
        bias = self.bias_sigma * case_generator(seed, case, "navigation_bias").standard_normal(6)
        ranged = self.range_bias_fraction * float(
            case_generator(seed, case, "navigation_range").standard_normal()
        )
        return NavigationErrors(bias, self.noise_sigma, int(seed), int(case), ranged,
                                self.range_noise_fraction)  # fmt: skip


@dataclass(frozen=True, eq=False)
class NavigationErrors:
    """A case's navigation errors: ``bias`` (6,) plus white noise of ``noise_sigma`` (6,),
    components ``(north, east, down, v_north, v_east, v_down)`` (m, m/s), and on the down
    position ``range_bias`` plus white noise of ``range_sigma`` (fractions of the height
    above the landing surface)."""

    bias: Array
    noise_sigma: Array
    seed: int
    case: int
    range_bias: float = 0.0
    range_sigma: float = 0.0

    def errors(self, count: int, heights: ArrayLike | None = None) -> Array:
        """The errors of samples ``0 .. count - 1``, shape ``(count, 6)``; with ``heights``
        (``(count,)``, m above the landing surface, negatives as 0) the range-proportional
        down error too.

        Sample ``j`` is the same whatever ``count`` (> ``j``) is asked for: the noise comes
        from the case's own streams, drawn in sample order.
        """
        if not np.any(self.noise_sigma):
            out = np.tile(self.bias, (int(count), 1))
        else:
            rng = case_generator(self.seed, self.case, "navigation_noise")
            out = self.bias + self.noise_sigma * rng.standard_normal((int(count), 6))
        if heights is not None:
            h = np.maximum(np.asarray(heights, dtype=float).reshape(int(count)), 0.0)
            draws = case_generator(self.seed, self.case, "navigation_range")
            draws.standard_normal()  # the case's bias fraction
            out[:, 2] += h * (self.range_bias + self.range_sigma * draws.standard_normal(h.size))
        return np.asarray(out)

    def seen(self, truth: ArrayLike) -> Array:
        """What the guidance sees of the true states ``truth`` (``(count, 6)``, samples in
        order): ``truth + errors(count)``."""
        states = np.atleast_2d(np.asarray(truth, dtype=float))
        if states.shape[1] != 6:
            raise MplcliError(
                f"navigation: expected states of shape (count, 6), not {states.shape}"
            )
        return np.asarray(states + self.errors(states.shape[0]))
