"""The trajectory cost of the seed's Appendix D, as pure numpy over one flown trajectory.

A trajectory is a mapping of output name -> 1-D array (the engine's record: ``time``,
``event``, ``gdalt``, ``gdlat``, ``long``, ``ur``, ``vr``, ``wr``, ``wprop``, ``thrust``,
``eta``, ``bnkang``, ...), its last row the end of the flight. :func:`evaluate` returns a
:class:`CostBreakdown`: the total and every term, so the best particle's terms can be kept.

Terms (each multiplied by its weight from :class:`CostConfig`; the seed's weights are the
defaults, see ``mplcli/data/campaign.toml``):

``end_alt``
    ``(altref - gdalt_end)^2``; ending more than ``altitude_tol_m`` *above* the surface
    (the lander never came down) multiplies the difference by ``above_surface_factor``
    (1e6) before squaring, as the seed did.
``end_north``, ``end_east``
    Squared north and east offsets of the end point from the target (m^2).
``end_ur``, ``end_vr``, ``end_wr``
    Squared end velocity components (the target velocity is zero).
``dist``, ``speed``
    ``sqrt(end_alt + end_north + end_east)`` (m) and the end speed (m/s). Their weights
    switch when the end is within ``near_m``: far from the target distance dominates
    (1000 vs 250), near it speed does (250 vs 1000), the seed's commented-out rule.
``engine_alt``, ``engine_north``, ``engine_east``, ``engine_ur``, ``engine_vr``, ``engine_wr``
    The same at engine start (first row with thrust > 0), against a point
    ``engine_agl_m`` above the target; ``no_engine_cost`` (1e9) each if the engine never
    started.
``propellant_deficit``
    ``-wprop_end * 1e99`` if the end propellant is negative (the seed's term; the engine
    cuts at zero, so it stays 0 unless a model lets propellant go negative).
``propellant_used``
    Propellant burned (N): the "distant third" objective.
``track_alt``, ``track_north``, ``track_east``, ``glide``, ``altdiff``, ``delta``
    The seed's zero-weight extras: squared offsets summed over the last sixth of the
    record, ``1 / time_end``, the largest altitude rise between records, and the sum of the
    increases of the horizontal distance to the target.

Then, in the seed's order:

1. constraint check (before anything else): a parafoil-phase bank beyond
   ``parafoil_bank_limit_deg``, a thrust-phase bank beyond ``thrust_bank_limit_deg``, or a
   throttle outside ``[eta_min, eta_max]`` -> cost ``constraint_cost`` (1e99) times
   ``1 + constraint_excess_weight * excess``, the excess being how far beyond the limit the
   flight went, as a fraction of it (the throttle's: of its range; a failed flight counts
   :data:`FAILED_EXCESS`). With the weight 0 (the seed's) every broken limit costs the same
   flat barrier; with 1 (the campaign's) a swarm whose particles all break a limit still
   ranks them, and walks back inside;
2. goal shortcuts (only for a landing with propellant left and above the surface, as the
   seed required ``wprop >= 0``): ``dist <= goal_m`` and ``speed <= goal_mps`` -> 0;
   ``dist <= near_m`` and ``speed <= near_mps`` -> cost / ``near_divisor``; otherwise a
   run ending more than ``lost_min_m`` away and farther than it started -> x ``lost_factor``;
3. out of propellant (it reached zero) -> x ``out_of_propellant_factor`` (1e15);
4. below the surface (``min gdalt < altref - altitude_tol_m``, or the engine stopped the
   run with a ground impact before the touchdown event was armed) -> x
   ``below_surface_factor`` (1e55).

**Over a terrain** (``evaluate(..., on_terrain=True)``: a deck that names one, see
``docs/guide/terrain.md``) the surface is the local ground: every height above it
(``end_alt``, ``engine_alt``, ``track_alt``, the below-surface test) is the trajectory's
``hagl`` and the extremum ``min_hagl_m``, the target's altitude is the ground's height at
the target, and the miss is the horizontal distance and the end ``hagl`` in quadrature
(:func:`terrain_miss_m`). Without it the numbers are those above, bit for bit.

**Limits are checked on every integration step.** The engine measures, on every state
its flight loop accepts (every step of ``dt`` = 0.1 s, every event before and after its
inputs apply, the stop), the largest ``|bnkang|`` while lifting and while thrusting, the
throttle range while thrusting, and the smallest ``gdalt`` and ``wprop``
(:attr:`mplcli.engine.BatchResult.extrema`, :data:`EXTREMA`). Given those (``extrema``),
the constraint check, the below-surface test and the out-of-propellant test read them, so
a bank ramp (``bnkpc(2)``) that passes a limit between two records, or at the end of a
segment just before the next event re-sets it, is caught. Without them (a trajectory read
back from a file, hand-built records) the tests read the recorded rows (every ``pinc`` =
2 s and at every event), as the seed checked POST's printed output. The engine's phases
are physical: "lifting" is a non-zero lift coefficient, which on the MPL deck is exactly
the parafoil's events ``firewire_event`` (25) to ``jettison_event`` (250) the records are
split by; "thrusting" is thrust > 0 in both.

Differences from the seed's listing, which had bugs: distances use the true local radii
(the listing's Mars radius was ``3393940 + 3376780/2``, and it ignored ``cos(lat)`` for
east distances); the engine-start latitude and longitude terms are in metres (the listing
squared degrees, making them ~1e-10 of the others: the default weights keep that small
influence, see the config); "farther than it started" compares with the start (the listing
compared the end distance with itself).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mplcli.environment.geodesy import RE_M, RP_M, distance_m, tangent_offsets
from mplcli.errors import MplcliError

Array = NDArray[np.float64]

#: Every term, in the order results tables list them.
TERMS: tuple[str, ...] = (
    "end_alt", "end_north", "end_east", "end_ur", "end_vr", "end_wr", "dist", "speed",
    "engine_alt", "engine_north", "engine_east", "engine_ur", "engine_vr", "engine_wr",
    "propellant_deficit", "propellant_used",
    "track_alt", "track_north", "track_east", "glide", "altdiff", "delta",
)  # fmt: skip

#: The seed's weights (Appendix D); ``dist`` and ``speed`` switch near the target.
SEED_WEIGHTS: dict[str, float] = {
    "end_alt": 10.0, "end_north": 10.0, "end_east": 10.0,
    "end_ur": 10.0, "end_vr": 10.0, "end_wr": 30.0,
    "engine_alt": 10.0, "engine_north": 3e-9, "engine_east": 3e-9,
    "engine_ur": 0.0, "engine_vr": 0.0, "engine_wr": 0.0,
    "propellant_deficit": 10.0, "propellant_used": 0.0,
    "track_alt": 0.0, "track_north": 0.0, "track_east": 0.0,
    "glide": 0.0, "altdiff": 0.0, "delta": 0.0,
}  # fmt: skip

#: Engine stops that mean the lander hit the ground before its touchdown event was armed.
CRASH_STATUSES = frozenset({"impact", "altmin"})
#: Engine stops that leave no usable flight.
FAILED_STATUSES = frozenset({"nan", "steps"})
#: The excess a failed flight counts (and the most any broken limit counts): worse than
#: any limit broken by a finite amount.
FAILED_EXCESS = 1e6


@dataclass(frozen=True)
class CostConfig:
    """Weights, limits, penalties and shortcuts of the cost (defaults: the seed's)."""

    weights: Mapping[str, float] = field(default_factory=lambda: dict(SEED_WEIGHTS))
    dist_weight_far: float = 1000.0
    speed_weight_far: float = 250.0
    dist_weight_near: float = 250.0
    speed_weight_near: float = 1000.0
    parafoil_bank_limit_deg: float = 60.0
    thrust_bank_limit_deg: float = 180.0
    eta_min: float = 0.0
    eta_max: float = 1.0
    constraint_cost: float = 1e99
    constraint_excess_weight: float = 0.0
    altitude_tol_m: float = 0.1
    above_surface_factor: float = 1e6
    engine_agl_m: float = 1000.0
    no_engine_cost: float = 1e9
    goal_m: float = 1.0
    goal_mps: float = 1.0
    near_m: float = 10.0
    near_mps: float = 5.0
    near_divisor: float = 10.0
    lost_min_m: float = 5000.0
    lost_factor: float = 1e6
    out_of_propellant_factor: float = 1e15
    propellant_tol_n: float = 1e-9
    below_surface_factor: float = 1e55
    jettison_event: float = 250.0
    firewire_event: float = 25.0

    def __post_init__(self) -> None:
        unknown = sorted(set(self.weights) - set(TERMS) - {"dist", "speed"})
        if unknown:
            raise MplcliError(
                f"cost weights: unknown term(s) {', '.join(unknown)}; terms are "
                + ", ".join(t for t in TERMS if t not in ("dist", "speed"))
            )
        if "dist" in self.weights or "speed" in self.weights:
            raise MplcliError(
                "cost weights: set dist and speed with dist_weight_far/near and "
                "speed_weight_far/near"
            )
        merged = {**{t: 0.0 for t in SEED_WEIGHTS}, **dict(self.weights)}
        for k, v in merged.items():
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise MplcliError(f"cost weights: {k} must be a finite number >= 0, got {v!r}")
        object.__setattr__(self, "weights", {k: float(v) for k, v in merged.items()})


@dataclass(frozen=True)
class CostBreakdown:
    """The cost of one trajectory and everything that went into it."""

    cost: float
    terms: dict[str, float]
    weights: dict[str, float]
    miss_distance_m: float
    touchdown_speed_mps: float
    constraint: str  # "" or which limit was broken
    goal: str  # "met" (<= goal_m, goal_mps), "near" (cost / near_divisor) or ""
    lost: bool
    out_of_propellant: bool
    below_surface: bool

    @property
    def why(self) -> str:
        """A short reason a user reads: the penalties and limits that applied."""
        parts = []
        if self.constraint:
            parts.append(f"constraint: {self.constraint}")
        if self.below_surface:
            parts.append("below the surface")
        if self.out_of_propellant:
            parts.append("out of propellant")
        if self.lost:
            parts.append("ended farther away than it started")
        if self.goal:
            parts.append(f"goal {self.goal}")
        return "; ".join(parts)


def local_offsets_m(
    gdlat: Array, long: Array, target: Mapping[str, float], re: float = RE_M, rp: float = RP_M
) -> tuple[Array, Array]:
    """North and east offsets (m) of points from the target, in its local tangent plane
    (:func:`mplcli.environment.geodesy.tangent_offsets` at the target and its altitude)."""
    return tangent_offsets(gdlat, long, target["latrefgd"], target["lonref"],
                           float(target.get("altref", 0.0)), re, rp)  # fmt: skip


def terrain_miss_m(
    gdlat: float,
    long: float,
    hagl: float,
    target: Mapping[str, float],
    re: float = RE_M,
    rp: float = RP_M,
) -> float:
    """The miss (m) of a point over a terrain: its horizontal distance from the target (the
    two carried to the target's altitude, ``target["altref"]``: the ground's height there)
    and its height above the local ground ``hagl``, added in quadrature."""
    alt = float(target["altref"])
    horizontal = distance_m(gdlat, long, alt, target["latrefgd"], target["lonref"], alt, re, rp)
    return float(math.hypot(float(horizontal), hagl))


def miss_distance_m(
    gdlat: float,
    long: float,
    gdalt: float,
    target: Mapping[str, float],
    re: float = RE_M,
    rp: float = RP_M,
) -> float:
    """Straight-line distance (m) from a point to the target, as ``mplcli run`` reports it."""
    return float(distance_m(gdlat, long, gdalt, target["latrefgd"], target["lonref"],
                            target["altref"], re, rp))  # fmt: skip


#: The engine's per-step extrema the cost reads (names of
#: :attr:`mplcli.engine.BatchResult.extrema`); NaN: the phase never occurred.
EXTREMA: tuple[str, ...] = (
    "max_bank_lifting_deg", "max_bank_thrusting_deg", "min_eta_thrusting", "max_eta_thrusting",
    "min_gdalt_m", "min_wprop_n",
)  # fmt: skip


def _excess(value: float, limit: float) -> float:
    """How far ``value`` is beyond ``limit``, as a fraction of the limit (0 within it)."""
    return max(0.0, (value - limit) / max(abs(limit), 1e-12))


def _constraint(traj: Mapping[str, Array], cfg: CostConfig,
                extrema: Mapping[str, float] | None) -> tuple[str, float]:  # fmt: skip
    """The first limit broken (``""``: none) and how far beyond it the flight went, as a
    fraction of the limit (the throttle's: of its range)."""
    span = max(cfg.eta_max - cfg.eta_min, 1e-12)
    if extrema is not None:  # a NaN (the phase never occurred) is within every limit
        x = {k: float(extrema[k]) for k in EXTREMA}
        foil_bank, thrust_bank = x["max_bank_lifting_deg"], x["max_bank_thrusting_deg"]
        eta_hi, eta_lo = x["max_eta_thrusting"], x["min_eta_thrusting"]
    else:
        event = np.asarray(traj["event"], dtype=float)
        bank = np.abs(np.asarray(traj["bnkang"], dtype=float))
        eta = np.asarray(traj["eta"], dtype=float)
        powered = np.asarray(traj["thrust"], dtype=float) > 0
        foil = (event >= cfg.firewire_event) & (event < cfg.jettison_event)
        nan = float("nan")
        foil_bank = float(np.max(bank[foil])) if foil.any() else nan
        thrust_bank = float(np.max(bank[powered])) if powered.any() else nan
        eta_hi = float(np.max(eta[powered])) if powered.any() else nan
        eta_lo = float(np.min(eta[powered])) if powered.any() else nan
    if foil_bank > cfg.parafoil_bank_limit_deg:
        return (f"parafoil bank beyond +-{cfg.parafoil_bank_limit_deg:g} deg",
                _excess(foil_bank, cfg.parafoil_bank_limit_deg))  # fmt: skip
    if thrust_bank > cfg.thrust_bank_limit_deg:
        return (f"thrust-phase bank beyond +-{cfg.thrust_bank_limit_deg:g} deg",
                _excess(thrust_bank, cfg.thrust_bank_limit_deg))  # fmt: skip
    if eta_hi > cfg.eta_max or eta_lo < cfg.eta_min:
        excess = max(eta_hi - cfg.eta_max, cfg.eta_min - eta_lo, 0.0) / span
        return f"throttle outside [{cfg.eta_min:g}, {cfg.eta_max:g}]", excess
    return "", 0.0


def evaluate(
    traj: Mapping[str, Array],
    target: Mapping[str, float],
    cfg: CostConfig,
    status: str = "ok",
    extrema: Mapping[str, float] | None = None,
    on_terrain: bool = False,
) -> CostBreakdown:
    """The Appendix D cost of one trajectory (see the module docstring).

    Parameters
    ----------
    traj
        Output name -> 1-D array, one entry per record, the last the end of the flight.
    target
        ``lonref``, ``latrefgd`` (deg) and ``altref`` (m).
    cfg
        Weights, limits and penalties.
    status
        How the engine's run ended: ``"impact"`` or ``"altmin"`` (the ground was reached
        before the touchdown event could fire: a crash) count as below the surface;
        ``"nan"`` or ``"steps"`` (no usable flight) cost the constraint barrier.
    extrema
        The engine's per-step extrema of the flight (at least the names of
        :data:`EXTREMA`; :attr:`mplcli.engine.BatchResult.extrema` of its row, or
        :attr:`mplcli.engine.Trajectory.extrema`): the limits, the below-surface and the
        out-of-propellant tests then read them rather than the records (which miss what
        happens between two rows). None or empty: the records only.
    on_terrain
        The flight is over a named terrain (``[flight] terrain``): the height above the
        surface is the trajectory's ``hagl`` (and the extremum ``min_hagl_m``), the height
        above the local ground, rather than ``gdalt - altref``; ``target["altref"]`` is the
        ground's height at the target (the tangent plane's and the horizontal distance's
        altitude), and the miss is :func:`terrain_miss_m`. A flight that ends where the
        terrain has no height (off its grid) is a failed flight.
    """
    w = dict(cfg.weights)
    gdalt = np.asarray(traj["gdalt"], dtype=float)
    north, east = local_offsets_m(traj["gdlat"], traj["long"], target)
    ur, vr, wr = (np.asarray(traj[k], dtype=float) for k in ("ur", "vr", "wr"))
    wprop = np.asarray(traj["wprop"], dtype=float)
    thrust = np.asarray(traj["thrust"], dtype=float)
    time = np.asarray(traj["time"], dtype=float)
    altref = float(target["altref"])

    if on_terrain:
        dalt = np.asarray(traj["hagl"], dtype=float)
        miss = terrain_miss_m(float(traj["gdlat"][-1]), float(traj["long"][-1]), dalt[-1], target)
    else:
        dalt = gdalt - altref
        miss = miss_distance_m(float(traj["gdlat"][-1]), float(traj["long"][-1]), gdalt[-1],
                               target)  # fmt: skip
    speed = float(math.sqrt(ur[-1] ** 2 + vr[-1] ** 2 + wr[-1] ** 2))
    terms: dict[str, float] = dict.fromkeys(TERMS, 0.0)

    extrema = extrema or None  # an empty mapping (a trajectory built from records): records
    constraint, excess = _constraint(traj, cfg, extrema)
    if status in FAILED_STATUSES:
        constraint, excess = f"flight failed ({status})", FAILED_EXCESS
    elif on_terrain and not math.isfinite(dalt[-1]):
        constraint, excess = "flight failed (ended off the terrain)", FAILED_EXCESS
    if constraint:
        grade = 1.0 + cfg.constraint_excess_weight * min(excess, FAILED_EXCESS)
        cost = cfg.constraint_cost * grade
        return CostBreakdown(cost, terms, w, miss, speed, constraint, "", False, False, False)

    end_alt = -dalt[-1] if on_terrain else altref - gdalt[-1]
    if -end_alt > cfg.altitude_tol_m:
        end_alt *= cfg.above_surface_factor
    terms["end_alt"] = end_alt**2
    terms["end_north"] = float(north[-1] ** 2)
    terms["end_east"] = float(east[-1] ** 2)
    terms["end_ur"], terms["end_vr"], terms["end_wr"] = (float(v[-1] ** 2) for v in (ur, vr, wr))
    dist = math.sqrt(terms["end_alt"] + terms["end_north"] + terms["end_east"])
    terms["dist"], terms["speed"] = dist, speed

    on = np.flatnonzero(thrust > 0)
    if on.size:
        i = int(on[0])
        if on_terrain:
            terms["engine_alt"] = float((cfg.engine_agl_m - dalt[i]) ** 2)
        else:
            terms["engine_alt"] = float((altref + cfg.engine_agl_m - gdalt[i]) ** 2)
        terms["engine_north"], terms["engine_east"] = float(north[i] ** 2), float(east[i] ** 2)
        terms["engine_ur"], terms["engine_vr"], terms["engine_wr"] = (
            float(v[i] ** 2) for v in (ur, vr, wr)
        )
    else:
        for k in ("alt", "north", "east", "ur", "vr", "wr"):
            terms[f"engine_{k}"] = cfg.no_engine_cost

    terms["propellant_deficit"] = float(-wprop[-1] * 1e99) if wprop[-1] < 0 else 0.0
    terms["propellant_used"] = float(wprop[0] - wprop[-1])
    tail = slice(len(gdalt) - max(len(gdalt) // 6, 1), None)
    if on_terrain:  # off the grid (NaN) a record has no height above the ground
        terms["track_alt"] = float(np.nansum(dalt[tail] ** 2))
        if not math.isfinite(terms["engine_alt"]):
            terms["engine_alt"] = cfg.no_engine_cost
    else:
        terms["track_alt"] = float(np.sum(dalt[tail] ** 2))
    terms["track_north"] = float(np.sum(north[tail] ** 2))
    terms["track_east"] = float(np.sum(east[tail] ** 2))
    terms["glide"] = float(1.0 / time[-1]) if time[-1] > 0 else 0.0
    terms["altdiff"] = float(np.max(np.diff(gdalt))) if len(gdalt) > 1 else 0.0
    ground = np.hypot(north, east)
    rises = np.diff(ground)
    terms["delta"] = float(np.sum(rises[rises > 0]))

    near = dist <= cfg.near_m
    w["dist"] = cfg.dist_weight_near if near else cfg.dist_weight_far
    w["speed"] = cfg.speed_weight_near if near else cfg.speed_weight_far
    cost = float(sum(terms[k] * w[k] for k in TERMS))

    min_wprop = float(np.min(wprop))
    if on_terrain:  # the lowest height above the local ground
        min_height = float(np.nanmin(dalt)) if np.isfinite(dalt).any() else math.nan
        if extrema is not None:
            min_height = float(np.fmin(min_height, extrema["min_hagl_m"]))
        floor = -cfg.altitude_tol_m
    else:
        min_height = float(np.min(gdalt))
        if extrema is not None:
            min_height = float(np.fmin(min_height, extrema["min_gdalt_m"]))
        floor = altref - cfg.altitude_tol_m
    if extrema is not None:
        min_wprop = float(np.fmin(min_wprop, extrema["min_wprop_n"]))
    out_of_propellant = bool(min_wprop <= cfg.propellant_tol_n)
    below = status in CRASH_STATUSES or bool(min_height < floor)
    landed = not (out_of_propellant or below)
    goal, lost = "", False
    if dist <= cfg.goal_m and speed <= cfg.goal_mps and landed:
        cost, goal = 0.0, "met"
    elif dist <= cfg.near_m and speed <= cfg.near_mps and landed:
        cost, goal = cost / cfg.near_divisor, "near"
    elif dist > cfg.lost_min_m:
        height = dalt[0] if math.isfinite(dalt[0]) else gdalt[0] - altref  # off the grid
        start = math.sqrt(height**2 + north[0] ** 2 + east[0] ** 2)
        if dist > start:
            cost, lost = cost * cfg.lost_factor, True
    if out_of_propellant:
        cost *= cfg.out_of_propellant_factor
    if below:
        cost *= cfg.below_surface_factor
    return CostBreakdown(cost, terms, w, miss, speed, "", goal, lost, out_of_propellant, below)
