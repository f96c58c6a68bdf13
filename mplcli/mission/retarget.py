"""A closed-loop state's flight over a terrain (``mplcli closed-loop --terrain``): which
touchdowns are on a hazard, and with ``--hazard-avoid`` the retargeting at the jettison
(:mod:`mplcli.mission.hazards`) flown as a second pass of the same cases.

:func:`fly_over_terrain` flies the cases once; over a terrain it builds the state's hazard
map around the deck's target and, when the state avoids, chooses each case's target from
its jettison state and flies the cases again with the powered law's aim offset set to it.
The second flight is the first up to the jettison (the same deck, case and kernel), so the
rows are a function of the case alone: the same on any number of workers, after a resume,
and when a case is re-flown alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mplcli.engine import BatchResult
from mplcli.engine import layout as L
from mplcli.engine.integrator import MISC_NAMES
from mplcli.engine.result import target_offsets
from mplcli.environment.dispersed import DescentCase
from mplcli.environment.terrain.hazard import HazardSettings
from mplcli.errors import MplcliError
from mplcli.mission.dispersed import DispersedDeck, fly_cases

Array = NDArray[np.float64]

#: Columns of a run over a terrain (``--terrain``), after :data:`ROW_COLUMNS`: whether the
#: touchdown is on a hazard (1) or on safe ground (0), how far the target was moved at the
#: jettison (m; 0 kept; NaN without avoidance, when no safe spot was reachable, or when the
#: jettison never fired), the target flown to (the deck's, or the retargeted one) and its
#: offset from the deck's target (the powered law's aim offset, north, east, up: m), and
#: where it ended (deg).
HAZARD_COLUMNS: tuple[str, ...] = (
    "on_hazard", "retarget_m", "target_lat_deg", "target_lon_deg", "target_alt_m",
    "aim_north_m", "aim_east_m", "aim_up_m", "touchdown_lat_deg", "touchdown_lon_deg",
)  # fmt: skip
#: Half-size (m) of the hazard map around the target: it holds the powered descent's
#: reachable footprint (a few hundred metres from 1,000 m up) and the touchdowns of the
#: cases that do not avoid (a touchdown off the map counts as on a hazard).
MAP_HALF_SIZE_M = 1000.0


@dataclass(frozen=True)
class HazardTask:
    """A state's ground and what is done about its hazards: the deck's ``terrain`` text,
    the lander's limits, whether the powered descent diverts to a safe spot at the jettison
    (:mod:`mplcli.mission.hazards`), and the half-size of the map (m)."""

    terrain: str
    settings: HazardSettings = field(default_factory=HazardSettings)
    avoid: bool = False
    half_size_m: float = MAP_HALF_SIZE_M


def aim_offsets(batch: BatchResult, hazards: Mapping[str, Array]) -> dict[str, Array]:
    """:meth:`~mplcli.engine.BatchResult.target_offsets` to each trajectory's flown target
    (``target_lat_deg``, ``target_lon_deg``, ``target_alt_m`` of ``hazards``)."""
    misc = np.array(batch.misc, dtype=float, copy=True)
    for key, name in (("target_lat_deg", "latrefgd"), ("target_lon_deg", "lonref"),
                      ("target_alt_m", "altref")):  # fmt: skip
        misc[:, MISC_NAMES.index(name)] = hazards[key]
    return target_offsets(batch.final, misc)


def _nav_bias(batch: BatchResult, i: int) -> Array:
    """Trajectory ``i``'s navigation bias ``navb(1..6)`` (0 where the deck sets none)."""
    out = np.zeros(6)
    for k in range(6):
        try:
            out[k] = batch.values[i, batch.program.column_of(f"navb({k + 1})")]
        except MplcliError:
            pass
    return out


def fly_over_terrain(
    hz: HazardTask | None, dispersed: DispersedDeck, cases: Sequence[DescentCase | int]
) -> tuple[BatchResult, dict[str, Array]]:
    """Fly ``cases``; over a terrain (``hz``) also say which touch down on a
    hazard and, with avoidance, fly them again to the target each chose at the jettison.

    The second flight is the first one up to the jettison (the same deck, case and
    kernel), where the target inputs take each case's choice: the nearest safe spot to
    the deck's target inside the footprint the powered law can reach, chosen from the
    navigated jettison state (the true state plus the case's navigation bias; its white
    noise, which the powered law smooths, is left out: it moves the footprint by metres)
    on the hazard map of the case's terrain (:func:`mplcli.mission.hazards.choose_target`).
    The choice is a function of the case alone, so a case re-flown alone makes the same one.
    """
    flown = fly_cases(dispersed, cases, record=True, threads=1)
    if hz is None:
        return flown, {}
    from mplcli.environment.geodesy import tangent_point
    from mplcli.environment.terrain import FlatTerrain
    from mplcli.environment.terrain.hazard import hazard_map
    from mplcli.environment.terrain.spec import load_terrain, parse_terrain
    from mplcli.mission import hazards as H
    from mplcli.mission.guided import JETTISON

    program = flown.program
    s0 = program.arrays["s0"]
    misc = flown.misc
    re, rp = float(misc[0, MISC_NAMES.index("re")]), float(misc[0, MISC_NAMES.index("rp")])
    lat0, lon0, alt0 = (float(misc[0, MISC_NAMES.index(k)]) for k in ("latrefgd", "lonref",
                                                                       "altref"))  # fmt: skip
    target = (lat0, lon0, alt0)
    terrain = load_terrain(parse_terrain(hz.terrain), re, rp) or FlatTerrain(target[2])
    hmap = hazard_map(terrain, hz.settings, centre=(lat0, lon0), half_size_m=hz.half_size_m,
                      spacing_m=2.0)  # fmt: skip
    n = len(flown)
    moved = np.full(n, np.nan)
    if hz.avoid:
        model = H.powered_model(dispersed.deck, s0)
        jet = [e.number for e in program.events].index(JETTISON)
        choices = []
        for i in range(n):
            if flown.event_state[i, jet] != L.EV_FIRED:
                choices.append(H.Retarget(lat0, lon0, alt0, 0.0, 0.0, 0.0, 0.0, False))
                continue
            row = flown.records[flown.offsets[i] + flown.event_row[i, jet]]
            bias = _nav_bias(flown, i)
            lat, lon = tangent_point(bias[0], bias[1], float(row[L.O_GDLAT]),
                                     float(row[L.O_LONG]), float(row[L.O_GDALT]),
                                     re, rp)  # fmt: skip
            state = H.DivertState(float(lat), float(lon), float(row[L.O_GDALT]) - bias[2],
                                  float(row[L.O_UR]) + bias[3], float(row[L.O_VR]) + bias[4],
                                  float(row[L.O_WR]) + bias[5], float(row[L.O_WEIGHT]),
                                  float(row[L.O_WPROP]))  # fmt: skip
            choices.append(H.choose_target(hmap, terrain, model, state, target))
        moved = np.array([c.moved_m if c.found else np.nan for c in choices])
        flown = fly_cases(dispersed, cases, params=H.retarget_params(choices), record=True,
                          threads=1)  # fmt: skip
        aims = np.array([(c.lat_deg, c.lon_deg, c.alt_m, c.north_m, c.east_m, c.up_m)
                         for c in choices])  # fmt: skip
    else:
        aims = np.tile(np.array([*target, 0.0, 0.0, 0.0]), (n, 1))
    final = flown.final
    on = hmap.is_hazard(final[:, L.O_GDLAT], final[:, L.O_LONG]).astype(float)
    out = {"on_hazard": on, "retarget_m": moved}
    out.update({name: aims[:, k] for k, name in enumerate(HAZARD_COLUMNS[2:8])})
    out["touchdown_lat_deg"] = np.asarray(final[:, L.O_GDLAT], dtype=float)
    out["touchdown_lon_deg"] = np.asarray(final[:, L.O_LONG], dtype=float)
    return flown, out
