"""Hazard-aware retargeting of the powered descent (#20): what the powered law can still
reach from the jettison, and the safe spot it diverts to.

At the jettison (event 250, 1,000 m above the ground over a terrain) the lander makes one
hazard-detection pass: it looks at the hazard map of the ground below
(:func:`mplcli.environment.terrain.hazard.hazard_map`, the map a hazard-detection sensor or
an onboard map gives, in the map's frame), and, when its target is not in the safe set,
moves the target to the nearest safe spot inside its reachable footprint; the powered law
then flies to that point (:func:`retarget_params`: the deck's ``latrefgd``, ``lonref``
and ``altref`` at event 250). The choice is made from the *navigated* jettison state (the
true one plus the case's navigation bias), so the chosen point is where the lander thinks
it is; the touchdown misses it by the navigation error, which the map's margin covers.

The footprint (:class:`Footprint`) is computed from the powered law's own plan
(:mod:`mplcli.engine.guidance`): the vertical channel's time-to-go ``T`` from the jettison
state (:func:`~mplcli.engine.guidance.shortest_tgo`, at ``plan_fraction`` of full thrust,
as the law plans it), and for an aim point moved by ``d`` the ZEM/ZEV profile's thrust
accelerations at both ends, ``a(0) + 6 d / T^2`` and ``a(T) - 6 d / T^2`` horizontally.
A point is reachable when the profile stays within full thrust and the tilt cone at both
ends (as :func:`~mplcli.engine.guidance.shortest_tgo` requires of a plan) and the
propellant it burns, with the final vertical segment's hover from ``final_height_m`` at
``final_rate_mps``, is within the share the law budgets (:data:`FUEL_SHARE`) of what is left.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mplcli.deck import Deck
from mplcli.engine import guidance as G
from mplcli.environment.geodesy import cartesian_from_geodetic, tangent_offsets
from mplcli.environment.terrain import Terrain
from mplcli.environment.terrain.hazard import HazardMap
from mplcli.environment.terrain.spec import parse_terrain
from mplcli.errors import MplcliError
from mplcli.mission.guided import JETTISON, guidance_params

Array = NDArray[np.float64]

#: The share of the propellant left a divert may plan to burn (the powered law's own final
#: budget, :data:`mplcli.engine.guidance.FUEL_SHARE`).
FUEL_SHARE = G.FUEL_SHARE
#: Points along the ZEM/ZEV profile at which its thrust is integrated for the propellant.
PROFILE_SAMPLES = 16


@dataclass(frozen=True)
class PoweredModel:
    """What the footprint needs of the vehicle and the powered law (:func:`powered_model`)."""

    thrust_n: float
    loss_n: float
    eta_min: float
    eta_max: float
    tilt_max_deg: float
    plan_fraction: float
    final_height_m: float
    final_rate_mps: float
    isp_s: float
    go: float
    mu: float
    omega: float
    re: float
    rp: float


def _input(deck: Deck, name: str, index: int | None = None) -> float | None:
    for event in deck.events:
        value = event.inputs.get(name)
        if value is None:
            continue
        if isinstance(value, Mapping) and index is not None:
            got = value.get(index)
            if isinstance(got, int | float) and not isinstance(got, bool):
                return float(got)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    return None


def powered_model(deck: Deck, s0: Array) -> PoweredModel:
    """The powered law's parameters for ``deck`` (:func:`~mplcli.mission.guided.
    guidance_params`), its engine's Mars Isp (``ispv(1)``: the deck's flow is the vacuum
    thrust over it, in weight units) and the planet's constants of the compiled settings
    ``s0``."""
    from mplcli.engine import layout as L

    _, powered = guidance_params(deck)
    isp = _input(deck, "ispv", 1)
    if isp is None or not isp > 0.0:
        raise MplcliError(f"{deck.path}: hazard avoidance needs the engine's ispv(1)")
    return PoweredModel(
        thrust_n=powered["thrust_n"], loss_n=powered["pressure_loss_n"],
        eta_min=powered["eta_min"], eta_max=powered["eta_max"],
        tilt_max_deg=powered["tilt_max_deg"], plan_fraction=powered["plan_fraction"],
        final_height_m=powered["final_height_m"], final_rate_mps=powered["final_rate_mps"],
        isp_s=float(isp), go=float(s0[L.S_GO]), mu=float(s0[L.S_MU]),
        omega=float(s0[L.S_OMEGA]), re=float(s0[L.S_RE]), rp=float(s0[L.S_RP]),
    )  # fmt: skip


@dataclass(frozen=True)
class DivertState:
    """The (navigated) state the divert is chosen from: position (deg, m above the
    spheroid), planet-relative velocity north, east, down (m/s), weight and propellant (N)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    vn: float
    ve: float
    vd: float
    weight_n: float
    wprop_n: float


@dataclass(frozen=True)
class Footprint:
    """The aim points the powered law can still reach (module docstring), as a test on
    north/east offsets (m) from a map's centre (:meth:`contains`): a kite around the
    vehicle's track (:func:`footprint`) cut by the propellant budget."""

    model: PoweredModel
    tgo_s: float
    mass_kg: float
    #: the vehicle (m from the map's centre) and its horizontal direction of motion
    vehicle_north_m: float
    vehicle_east_m: float
    heading: tuple[float, float]
    #: the kite: along the track from the vehicle, nearest and farthest stops (m) and the
    #: stop of uniform braking; across it, the half-width there (m)
    along_min_m: float
    along_max_m: float
    along_mid_m: float
    half_width_m: float
    #: horizontal thrust accelerations (m/s^2) of the ZEM/ZEV profile at its start and end,
    #: aiming at the current target; the vertical ones
    a0: tuple[float, float]
    a1: tuple[float, float]
    a0d: float
    a1d: float
    #: the current target's offset from the map's centre (m)
    target_north_m: float
    target_east_m: float
    #: propellant that may be planned for the profile and a transit (N); gravity (m/s^2)
    budget_n: float
    gravity_mps2: float

    def in_kite(self, north_m: Array, east_m: Array) -> NDArray[np.bool_]:
        """Whether points (m from the map's centre) are inside the kite."""
        dn = np.asarray(north_m, dtype=float) - self.vehicle_north_m
        de = np.asarray(east_m, dtype=float) - self.vehicle_east_m
        un, ue = self.heading
        x = dn * un + de * ue
        y = np.abs(-dn * ue + de * un)
        w = self.half_width_m
        if not w > 0.0:
            return np.zeros(np.broadcast(dn, de).shape, dtype=bool)
        low = self.along_min_m + (self.along_mid_m - self.along_min_m) * y / w
        high = self.along_max_m - (self.along_max_m - self.along_mid_m) * y / w
        return np.asarray((y <= w) & (x >= low) & (x <= high))

    def corners(self) -> Array:
        """The kite's corners (4, 2): north and east (m from the map's centre), in order
        round it (nearest stop, one side, farthest stop, the other side)."""
        un, ue = self.heading
        pts = [(self.along_min_m, 0.0), (self.along_mid_m, self.half_width_m),
               (self.along_max_m, 0.0), (self.along_mid_m, -self.half_width_m)]  # fmt: skip
        return np.array([(self.vehicle_north_m + x * un - y * ue,
                          self.vehicle_east_m + x * ue + y * un) for x, y in pts])  # fmt: skip

    def outside_m(self, north_m: Array, east_m: Array) -> Array:
        """Distance (m) of points from the kite (0 inside it)."""
        pn = np.asarray(north_m, dtype=float)
        pe = np.asarray(east_m, dtype=float)
        c = self.corners()
        best = np.full(np.broadcast(pn, pe).shape, np.inf)
        for k in range(4):
            an, ae = c[k]
            bn, be = c[(k + 1) % 4]
            dn, de = bn - an, be - ae
            length2 = dn * dn + de * de
            u = (
                np.clip(((pn - an) * dn + (pe - ae) * de) / length2, 0.0, 1.0)
                if length2 > 0
                else np.zeros_like(best)
            )
            best = np.minimum(best, np.hypot(pn - an - u * dn, pe - ae - u * de))
        return np.where(self.in_kite(pn, pe), 0.0, best)

    def transit_n(self, distance_m: Array) -> Array:
        """Propellant (N) of the final segment's transit over ``distance_m`` at hover
        thrust: accelerating and braking at the law's :data:`~mplcli.engine.guidance.
        FINAL_BRAKE_MPS2`, cruising at :data:`~mplcli.engine.guidance.FINAL_TRANSIT_MPS`."""
        d = np.asarray(distance_m, dtype=float)
        brake, cruise = G.FINAL_BRAKE_MPS2, G.FINAL_TRANSIT_MPS
        short = d * brake < cruise * cruise
        time = np.where(short, 2.0 * np.sqrt(d / brake), d / cruise + cruise / brake)
        return np.asarray(time * self.hover_flow_n_s)

    @property
    def hover_flow_n_s(self) -> float:
        """Propellant flow (N/s) at hover thrust."""
        m = self.model
        return (self.mass_kg * self.gravity_mps2 + m.loss_n) / m.isp_s

    def contains(self, north_m: Array, east_m: Array) -> NDArray[np.bool_]:
        """Whether aim points at these offsets (m) from the map's centre can be reached:
        the ZEM/ZEV profile's propellant to them, and the final segment's transit from the
        kite to them, within the budget."""
        if not (self.tgo_s > 0.0 and self.half_width_m > 0.0):
            return np.zeros(np.broadcast(np.asarray(north_m), np.asarray(east_m)).shape,
                            dtype=bool)  # fmt: skip
        need = self.propellant_n(north_m, east_m)
        need = need + self.transit_n(self.outside_m(north_m, east_m))
        return np.asarray(need <= self.budget_n)

    def propellant_n(self, north_m: Array, east_m: Array) -> Array:
        """Propellant (N) of the ZEM/ZEV profile to aim points at these offsets: its thrust
        (with the throttle floor) plus the nozzle loss, over the Isp, along the profile."""
        m = self.model
        k = 6.0 / (self.tgo_s * self.tgo_s)
        dn = np.asarray(north_m, dtype=float) - self.target_north_m
        de = np.asarray(east_m, dtype=float) - self.target_east_m
        h0n, h0e = self.a0[0] + k * dn, self.a0[1] + k * de
        h1n, h1e = self.a1[0] - k * dn, self.a1[1] - k * de
        tmin = max(m.eta_min * m.thrust_n - m.loss_n, 0.0)
        used = np.zeros(np.broadcast(dn, de).shape)
        for s in range(PROFILE_SAMPLES):
            w = (s + 0.5) / PROFILE_SAMPLES
            an = (1.0 - w) * h0n + w * h1n
            ae = (1.0 - w) * h0e + w * h1e
            ad = (1.0 - w) * self.a0d + w * self.a1d
            thrust = np.maximum(self.mass_kg * np.sqrt(an * an + ae * ae + ad * ad), tmin)
            used += (thrust + m.loss_n) / m.isp_s * (self.tgo_s / PROFILE_SAMPLES)
        return used


def _authority(model: PoweredModel, mass: float, ad: float) -> float:
    """The largest horizontal thrust acceleration (m/s^2) beside the vertical one ``ad``
    (down positive): within the tilt cone and full thrust; 0 when none is left."""
    up = -ad
    amax = (model.eta_max * model.thrust_n - model.loss_n) / mass
    if up <= 0.0 or up >= amax:
        return 0.0
    return min(math.tan(math.radians(model.tilt_max_deg)) * up, math.sqrt(amax**2 - up**2))


def _gravity(model: PoweredModel, lat: float, lon: float, alt: float) -> float:
    """The powered law's gravity: ``mu / r^2`` less the centrifugal term's vertical part."""
    x, y, z = cartesian_from_geodetic(math.radians(lat), math.radians(lon), alt, model.re, model.rp)
    r2 = x * x + y * y + z * z
    return model.mu / r2 - model.omega**2 * (x * x + y * y) / math.sqrt(r2)


#: Steps over the time-to-go at which the horizontal authority is evaluated (the kite).
AUTHORITY_STEPS = 200


def _bang_bang(weights: Array, authority: Array, first: float, integral: float) -> float:
    """``sum(weights * a)`` for ``a = first * authority`` up to the time where the integral of
    ``authority`` reaches ``integral`` and ``-first * authority`` after (a cell split in
    proportion)."""
    cum = np.cumsum(authority)
    before = np.clip((integral - (cum - authority)) / np.where(authority > 0, authority, 1.0),
                     0.0, 1.0)  # fmt: skip
    sign = first * (2.0 * before - 1.0)
    return float(np.sum(weights * authority * sign))


def kite(speed: float, authority: Array, tgo: float) -> tuple[float, float, float, float]:
    """The footprint's kite along and across the track (module docstring of
    :func:`footprint`): the nearest and farthest rest points along the track, the point
    of proportional braking, and the half-width across there (m from the vehicle);
    ``authority`` (m/s^2) at :data:`AUTHORITY_STEPS` equal steps of ``tgo``. None of them
    exists (NaN) when the authority cannot stop ``speed`` in time."""
    n = authority.size
    dt = tgo / n
    t = (np.arange(n) + 0.5) * dt
    a = np.asarray(authority * dt, dtype=np.float64)  # velocity each step can change by
    total = float(a.sum())
    if not total > speed:
        return math.nan, math.nan, math.nan, math.nan
    # a velocity change at t moves the rest point by (tgo - t) times it
    lever = np.asarray(tgo - t, dtype=np.float64)
    coast = speed * tgo
    # nearest: brake first (-), then push back (+); farthest: push first, then brake
    near = coast + _bang_bang(lever, a, -1.0, 0.5 * (total + speed))
    far = coast + _bang_bang(lever, a, 1.0, 0.5 * (total - speed))
    share = speed / total  # braking in proportion to the authority; the rest goes across
    mid = coast - share * float(np.sum(lever * a))
    rest = np.asarray(a * (1.0 - share), dtype=np.float64)
    width = _bang_bang(lever, rest, 1.0, 0.5 * float(rest.sum()))
    return near, far, mid, width


def footprint(model: PoweredModel, state: DivertState, target: tuple[float, float, float],
              hmap: HazardMap) -> Footprint:  # fmt: skip
    """The reachable footprint from ``state`` around the current ``target``
    (``latrefgd``, ``lonref``, ``altref``), in ``hmap``'s frame.

    The powered law's time-to-go ``T`` is its vertical channel's (module docstring). Over
    ``T`` the horizontal motion is a double integrator whose thrust acceleration is held
    within the authority ``A(t)`` left beside the vertical ZEM/ZEV profile's thrust (linear
    in time between its two ends): the tilt cone and full thrust (:func:`kite`). Along the
    track (speed ``v``) it can come to rest anywhere between the two bang-bang stops
    (brake at ``A`` first, then push back; or push first, then brake); braking in
    proportion to ``A`` (``v / int A``), the rest of ``A``, flown across the track one way
    and then back, moves that stop either side by the half-width. The reachable set of a
    linear system with a convex control set is convex, so it holds the kite of these four
    points. An aim point in the kite is reachable where the ZEM/ZEV profile to it burns at
    most the budget.
    """
    tlat, tlon, talt = target
    pn, pe = (float(v) for v in tangent_offsets(state.lat_deg, state.lon_deg, tlat, tlon, talt,
                                                model.re, model.rp))  # fmt: skip
    mass = state.weight_n / model.go
    g = _gravity(model, state.lat_deg, state.lon_deg, state.alt_m)
    h = state.alt_m - talt
    rd = model.final_height_m - h
    tmax = model.eta_max * model.thrust_n - model.loss_n
    vf = model.final_rate_mps
    tgo = G.shortest_tgo(0.0, 0.0, rd, 0.0, 0.0, state.vd, vf, g,
                         model.plan_fraction * tmax / mass, 1e9)  # fmt: skip
    if tgo < 0.0:
        tgo = G.shortest_tgo(0.0, 0.0, rd, 0.0, 0.0, state.vd, vf, g, tmax / mass, 1e9)
    tn, te = (float(v) for v in hmap.offsets(tlat, tlon))
    on, oe = (float(v) for v in hmap.offsets(state.lat_deg, state.lon_deg))
    speed = math.hypot(state.vn, state.ve)
    heading = (state.vn / speed, state.ve / speed) if speed > 0.0 else (1.0, 0.0)
    if tgo <= 0.0:
        return Footprint(model, -1.0, mass, on, oe, heading, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0),
                         (0.0, 0.0), 0.0, 0.0, tn, te, 0.0, g)  # fmt: skip
    a0n, a0e, a0d, a1n, a1e, a1d = G.zem_zev(tgo, pn, pe, rd, state.vn, state.ve, state.vd,
                                             vf, g)  # fmt: skip
    steps = (np.arange(AUTHORITY_STEPS) + 0.5) / AUTHORITY_STEPS
    authority = np.array([_authority(model, mass, a0d + (a1d - a0d) * w) for w in steps])
    near, far, mid, width = kite(speed, authority, tgo)
    if not math.isfinite(width):  # it cannot even stop in time: nothing is reachable
        near = far = mid = 0.5 * speed * tgo
        width = 0.0
    hover = model.final_height_m / vf * (mass * g + model.loss_n) / model.isp_s
    budget = FUEL_SHARE * state.wprop_n - hover
    return Footprint(model, float(tgo), mass, on, oe, heading, near, far, mid, width,
                     (a0n, a0e), (a1n, a1e), a0d, a1d, tn, te, budget, g)  # fmt: skip


@dataclass(frozen=True)
class Retarget:
    """The target the powered descent flies to: where (deg, m above the spheroid), its
    offset from the deck's target (north, east, up: m, the powered law's aim offset), how
    far it moved (m), and whether a safe reachable spot was found (if not, the target is
    kept)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    north_m: float
    east_m: float
    up_m: float
    moved_m: float
    found: bool


def choose_target(hmap: HazardMap, terrain: Terrain, model: PoweredModel, state: DivertState,
                  target: tuple[float, float, float]) -> Retarget:  # fmt: skip
    """The nearest safe spot to ``target`` that the powered descent can reach from
    ``state`` (the target itself when it is safe); the target kept when there is none.
    The new altitude is the terrain's height there (the powered law lands on it)."""
    fp = footprint(model, state, target, hmap)
    spot = hmap.nearest_safe(target[0], target[1], fp.contains)
    if spot is None or spot.distance_m == 0.0:
        return Retarget(*target, 0.0, 0.0, 0.0, 0.0, spot is not None)
    alt = float(terrain.height_above_spheroid_m(np.array(spot.lat_deg), np.array(spot.lon_deg)))
    north, east = tangent_offsets(spot.lat_deg, spot.lon_deg, target[0], target[1], target[2],
                                  model.re, model.rp)  # fmt: skip
    return Retarget(spot.lat_deg, spot.lon_deg, alt, float(north), float(east),
                    alt - target[2], spot.distance_m, True)  # fmt: skip


def aim_keys() -> tuple[str, str, str]:
    """The deck keys of the powered law's aim offset at the jettison (``gpar(15..17)@250``:
    :data:`~mplcli.mission.guided.POWERED_PARAMS` ``aim_north_m``, ``aim_east_m``,
    ``aim_up_m``)."""
    label = f"{JETTISON:g}"
    return (f"gpar({G.PW_AIMN + 1})@{label}", f"gpar({G.PW_AIME + 1})@{label}",
            f"gpar({G.PW_AIMH + 1})@{label}")  # fmt: skip


def retarget_params(choices: list[Retarget]) -> dict[str, Array]:
    """Per-trajectory values of the powered law's aim offset at the jettison
    (:func:`aim_keys`)."""
    north, east, up = aim_keys()
    return {north: np.array([c.north_m for c in choices]),
            east: np.array([c.east_m for c in choices]),
            up: np.array([c.up_m for c in choices])}  # fmt: skip


def state_terrain(text: str, state: int) -> str:
    """The terrain of state ``state`` when every state flies its own realization: the
    synthetic ``text`` with its seed (0 if not given) plus ``state``.

    Raises
    ------
    MplcliError
        For a terrain that is not synthetic (only a generated patch has a seed).
    """
    spec = parse_terrain(text)
    if spec.kind != "synthetic":
        raise MplcliError(f"--terrain-per-state needs a synthetic terrain, not {spec.kind!r}")
    seed = int(spec.option("seed") or 0) + int(state)
    words = [w for w in text.split()[1:] if not w.lower().startswith("seed=")]
    return " ".join(["synthetic", f"seed={seed}", *words])


def mpl_powered_model() -> tuple[PoweredModel, Deck]:
    """The powered model of the bundled MPL template under the replan law (its engine, Isp
    and the law's default parameters), and that deck (:func:`mplcli.mission.vehicle.
    mpl_vehicle`'s)."""
    from mplcli.deck import parse_text
    from mplcli.engine import compile_deck
    from mplcli.mission.guided import guided_deck
    from mplcli.mission.vehicle import any_state_text

    deck = guided_deck(parse_text(any_state_text(), "mpl.inp"), "replan")
    return powered_model(deck, compile_deck(deck).arrays["s0"]), deck


def jettison_weight(deck: Deck, wprop_n: float) -> float:
    """The MPL deck's weight (N) after the jettison with ``wprop_n`` of propellant left:
    the events up to and with the jettison (event 250) in order, each ``wgtsg`` setting the
    weight and each ``wjett`` taking off what it drops, less the propellant burnt
    (``wpropi - wprop``)."""
    weight = None
    for event in deck.events:
        if event.number > JETTISON:
            break
        value = event.inputs.get("wgtsg")
        if isinstance(value, int | float) and not isinstance(value, bool):
            weight = float(value)
        value = event.inputs.get("wjett")
        if weight is not None and isinstance(value, int | float) and not isinstance(value, bool):
            weight -= float(value)
    wpropi = _input(deck, "wpropi")
    if weight is None or wpropi is None:
        raise MplcliError(f"{deck.path}: no wgtsg or wpropi to weigh the lander")
    return weight - (wpropi - float(wprop_n))


def track_footprint(rows: pd.DataFrame, ground: Terrain, target: tuple[float, float, float],
                    hmap: HazardMap, height_m: float = 1000.0,
                    ) -> tuple[Footprint, DivertState] | None:  # fmt: skip
    """The footprint from the state of one trajectory's records (``rows``: ``time``,
    ``gdlat``, ``long``, ``gdalt``, ``ur``, ``vr``, ``wr``, ``wprop``, and ``weight`` if
    there) where it first comes down to ``height_m`` above ``ground`` (the jettison; the
    row of event 250 when the rows have ``event``), for the MPL lander's powered law
    (:func:`mpl_powered_model`); None when it never does. The state is the true one."""
    need = ("gdlat", "long", "gdalt", "ur", "vr", "wr", "wprop")
    missing = [c for c in need if c not in rows]
    if missing:
        raise MplcliError(f"a footprint needs the columns {', '.join(need)}; the trajectory "
                          f"has no {', '.join(missing)}")  # fmt: skip
    from mplcli.environment.terrain.sensor import ground_heights

    at = (np.flatnonzero(rows["event"].to_numpy(float) == JETTISON) if "event" in rows
          else np.zeros(0, dtype=np.intp))  # fmt: skip
    if not len(at):
        lat = rows["gdlat"].to_numpy(float)
        lon = rows["long"].to_numpy(float)
        hagl = rows["gdalt"].to_numpy(float) - ground_heights(ground, lat, lon)  # NaN: off it
        at = np.flatnonzero(hagl <= height_m)
    if not len(at):
        return None
    k = int(at[0])
    model, deck = mpl_powered_model()
    r = rows.iloc[k]
    weight = (float(r["weight"]) if "weight" in rows
              else jettison_weight(deck, float(r["wprop"])))  # fmt: skip
    state = DivertState(float(r["gdlat"]), float(r["long"]), float(r["gdalt"]), float(r["ur"]),
                        float(r["vr"]), float(r["wr"]), weight, float(r["wprop"]))  # fmt: skip
    return footprint(model, state, target, hmap), state
