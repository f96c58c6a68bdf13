"""The MPL problem bound to the engine: the compiled program of a handoff state, and the one
way control vectors (and per-row initial states) reach a compiled program.

:func:`mpl_program` renders ``templates/mpl.inp.j2`` for a state (controls at the middle of
their bounds: every flight replaces them) and compiles it once; :func:`apply_controls`
turns rows of control vectors into the engine's values matrix through
:func:`mplcli.engine.api.values_matrix`, each control going to the deck input
:data:`~mplcli.mission.controls.CONTROLS` names. Other decks whose inputs play the role of
controls (the open loop's generic deck) pass their own ``targets``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mplcli.deck import parse_text
from mplcli.engine import FlightProgram, compile_deck
from mplcli.engine.api import Params, values_matrix
from mplcli.engine.program import Key
from mplcli.environment.geodesy import RE_M, RP_M
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.errors import MplcliError
from mplcli.mission.controls import (
    DEFAULT_TARGET,
    control_space,
    deck_targets,
    render_state_text,
)
from mplcli.pipeline.columns import SPHERICAL

Array = NDArray[np.float64]


def mpl_program(
    state: Mapping[str, float],
    target: Mapping[str, float] | None = None,
    bounds: Mapping[str, object] | None = None,
    integrator: int = 1,
    terrain: str | None = None,
) -> FlightProgram:
    """The compiled MPL program of one handoff state.

    Parameters
    ----------
    state
        The handoff state (:data:`~mplcli.pipeline.columns.SPHERICAL` keys).
    target
        ``lonref``, ``latrefgd``, ``altref``; the seed's target by default.
    bounds
        Control bound overrides (see :func:`~mplcli.mission.controls.control_space`): the
        program's baseline controls sit at the middle of the box.
    integrator
        The deck's ``npc(2)`` (:data:`~mplcli.mission.controls.INTEGRATOR_CODES`).
    terrain
        The deck's ``terrain`` input, the ground it lands on: the jettison fires 1000 m
        above it and the touchdown on it (:func:`~mplcli.mission.controls.terrain_params`);
        None: the flat ground at ``altref``.
    """
    lower, upper = control_space(bounds).arrays()
    text = render_state_text(
        state, 0.5 * (lower + upper), target, integrator=integrator, terrain=terrain
    )
    return compile_deck(parse_text(text, "mpl.inp"))


def over_grid(terrain: str | None) -> bool:
    """True when ``terrain`` (a deck's ``terrain`` input, None: none) is not flat: the MPL
    deck's criteria and the cost's heights then read ``hagl`` (see
    :func:`~mplcli.mission.controls.terrain_params`, :func:`~mplcli.mission.cost.evaluate`).
    A flat ground's are written on ``gdalt`` against its level, as without a terrain."""
    if terrain is None or not terrain.split():
        return False
    return parse_terrain(terrain).kind != "flat"


def landing_target(target: Mapping[str, float] | None, terrain: str | None) -> dict[str, float]:
    """The point the MPL deck lands on: ``target`` (the seed's by default) with its altitude
    ``altref`` the ground's height there over ``terrain`` (a flat terrain's level; a grid's
    height at ``latrefgd``, ``lonref`` on the deck's spheroid). None, ``'flat'``: as given.

    Raises
    ------
    MplcliError
        For a malformed terrain, one that cannot be loaded, or a grid that has no height at
        the target (the target is off it).
    """
    aim = {k: float(v) for k, v in {**DEFAULT_TARGET, **(target or {})}.items()}
    if terrain is None or not terrain.split():
        return aim
    spec = parse_terrain(terrain)
    ground = load_terrain(spec, RE_M, RP_M)
    if ground is None:  # 'flat': the ground at altref
        return aim
    lat, lon = aim["latrefgd"], aim["lonref"]
    try:
        height = float(ground.height_above_spheroid_m(np.array(lat), np.array(lon)))
    except MplcliError as exc:
        raise MplcliError(f"terrain {terrain!r} at the target: {exc}") from None
    if not math.isfinite(height):
        raise MplcliError(
            f"terrain {terrain!r} has no height at the target ({lat:g} N, {lon:g} E): "
            "the target must lie on the terrain"
        )
    aim["altref"] = height
    return aim


def state_keys(program: FlightProgram) -> tuple[Key, ...]:
    """The program keys of a handoff state (first event, :data:`SPHERICAL` order)."""
    first = program.events[0].number
    return tuple((first, k, None) for k in SPHERICAL)


def apply_controls(
    program: FlightProgram,
    controls: ArrayLike,
    states: ArrayLike | None = None,
    targets: Sequence[Key] | None = None,
    extra: Params | None = None,
) -> Array:
    """The ``(n, m)`` values matrix of ``program`` with row ``i`` of ``controls`` applied.

    Parameters
    ----------
    program
        A compiled program (:func:`mpl_program`, or another deck with ``targets``).
    controls
        ``(n, k)``: column ``j`` sets ``targets[j]``.
    states
        ``(n, 6)`` initial states, :data:`SPHERICAL` order, set on the first event; None
        keeps the program's.
    targets
        The program key each control column sets; by default the 25 MPL controls
        (:func:`~mplcli.mission.controls.deck_targets`).
    extra
        More per-row or scalar values (``{key: scalar or (n,)}``, as ``values_matrix``).

    Raises
    ------
    MplcliError
        For a shape that does not fit, or a key the program does not set.
    """
    keys = deck_targets() if targets is None else tuple(targets)
    x = np.asarray(controls, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(keys):
        raise MplcliError(f"controls: expected shape (n, {len(keys)}), got {x.shape}")
    params: dict[object, ArrayLike] = {key: x[:, j] for j, key in enumerate(keys)}
    if states is not None:
        s = np.asarray(states, dtype=float)
        if s.shape != (x.shape[0], len(SPHERICAL)):
            raise MplcliError(
                f"states: expected shape ({x.shape[0]}, {len(SPHERICAL)}), got {s.shape}"
            )
        params.update({key: s[:, j] for j, key in enumerate(state_keys(program))})
    params.update(dict(extra or {}))
    return values_matrix(program, params, x.shape[0])
