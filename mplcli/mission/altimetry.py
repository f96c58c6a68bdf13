"""The topography sensor recorded along flown trajectories: one table of radar-altimeter
readings (:mod:`mplcli.environment.terrain.sensor`) per set of trajectories.

:func:`record_sensor` takes an engine :class:`~mplcli.engine.Trajectory`, or a
trajectories table (a campaign's or a closed-loop run's ``trajectories.parquet``, the
Parquet ``mplcli run -o`` writes: columns ``time``, ``gdlat``, ``long``, ``gdalt``, and
``state_id`` or ``state`` (with ``guidance`` and ``case``) telling the trajectories apart),
and the ground (a :class:`~mplcli.environment.terrain.Terrain` or the text of a deck's
``terrain`` input), and returns :data:`SENSOR_COLUMNS`: per reading, the trajectory, the
time and place, the true height above the ground, the measured range, the dropout and
status, the footprint, the distance to go to the trajectory's last point and the
terrain's deviation from its mean surface below the vehicle (Figure 21 of the seed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from mplcli.environment.geodesy import RE_M, RP_M, tangent_offsets
from mplcli.environment.terrain.grid import FlatTerrain, Terrain
from mplcli.environment.terrain.sensor import (
    RadarAltimeter,
    mean_surface_m,
    measure,
    resample_track,
)
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.errors import MplcliError

if TYPE_CHECKING:  # pragma: no cover
    from mplcli.engine import Trajectory

#: Columns that tell a table's trajectories apart, in the order they are grouped by.
KEY_COLUMNS = ("guidance", "state_id", "state", "case")
#: The columns a trajectories table must have.
TRACK_COLUMNS = ("time", "gdlat", "long", "gdalt")
#: The columns of :func:`record_sensor`'s table (after the key columns the source had).
SENSOR_COLUMNS = (
    "trajectory", "time", "gdlat", "long", "gdalt", "ground_m", "hagl_m", "measured_m",
    "true_range_m", "dropout", "status", "footprint_radius_m", "footprint_relief_m",
    "distance_to_go_m", "deviation_m",
)  # fmt: skip
#: The ground when a terrain input names the default (the flat ground at ``altref``) and
#: the source gives no ``altref``: the MPL deck's.
DEFAULT_ALTREF_M = 2500.0


def resolve_terrain(terrain: Terrain | str | None, altref_m: float = DEFAULT_ALTREF_M) -> Terrain:
    """The ground a terrain names: a terrain as given; the text of a deck's ``terrain``
    input parsed and loaded (relative file names from the current directory); the default
    (None, ``'flat'``) the flat ground at ``altref_m``."""
    if isinstance(terrain, Terrain):
        return terrain
    if terrain is None:
        return FlatTerrain(float(altref_m))
    ground = load_terrain(parse_terrain(terrain), RE_M, RP_M)
    return FlatTerrain(float(altref_m)) if ground is None else ground


def tracks(source: Trajectory | pd.DataFrame) -> list[tuple[dict[str, Any], pd.DataFrame]]:
    """The trajectories of ``source``, in the order they appear: ``(key, rows)`` with
    ``key`` the values of its :data:`KEY_COLUMNS`."""
    if not isinstance(source, pd.DataFrame):
        columns = source.columns
        return [({}, pd.DataFrame({k: np.asarray(columns[k]) for k in columns}))]
    missing = [c for c in TRACK_COLUMNS if c not in source.columns]
    if missing:
        raise MplcliError(f"the trajectories table has no {', '.join(missing)} column "
                          f"(expected {', '.join(TRACK_COLUMNS)})")  # fmt: skip
    keys = [c for c in KEY_COLUMNS if c in source.columns]
    if not keys:
        return [({}, source.reset_index(drop=True))]
    out = []
    for values, rows in source.groupby(keys, sort=False):
        values = values if isinstance(values, tuple) else (values,)
        out.append((dict(zip(keys, values, strict=True)), rows.reset_index(drop=True)))
    return out


def record_sensor(
    source: Trajectory | pd.DataFrame,
    terrain: Terrain | str | None,
    altimeter: RadarAltimeter | None = None,
    seed: int = 0,
    limit: int | None = None,
    mean_m: float | None = None,
) -> pd.DataFrame:
    """The altimeter's readings along each trajectory of ``source`` (module docstring).

    Parameters
    ----------
    source
        A flown :class:`~mplcli.engine.Trajectory` or a trajectories table.
    terrain
        The ground (:func:`resolve_terrain`; a trajectory's ``altref`` is its target's).
    altimeter
        The sensor (:class:`RadarAltimeter` defaults when None).
    seed
        Trajectory ``k`` (counted from 0 in the table's order) reads with
        ``SeedSequence(seed, spawn_key=(k,))``: the same seed, the same readings.
    limit
        Read only the first ``limit`` trajectories.
    mean_m
        The mean surface the deviation is measured from (m above the deck's spheroid);
        None: :func:`~mplcli.environment.terrain.sensor.mean_surface_m` of the terrain.
    """
    altimeter = altimeter or RadarAltimeter()
    altref = DEFAULT_ALTREF_M
    if not isinstance(source, pd.DataFrame):
        altref = float(source.target[2])
    ground = resolve_terrain(terrain, altref)
    mean = mean_surface_m(ground) if mean_m is None else float(mean_m)
    selected = tracks(source)[:limit]
    if not selected:
        raise MplcliError("the trajectories table has no rows")
    frames = []
    for k, (key, rows) in enumerate(selected):
        rows = rows[np.isfinite(rows["time"].to_numpy(float))]
        clock, track = resample_track(
            rows["time"].to_numpy(float),
            {c: rows[c].to_numpy(float) for c in TRACK_COLUMNS[1:]},
            altimeter.rate_hz,
        )
        stream = np.random.SeedSequence(seed, spawn_key=(k,))
        readings = measure(altimeter, ground, clock, track["gdlat"], track["long"],
                           track["gdalt"], stream)  # fmt: skip
        frame = pd.DataFrame(readings.columns())
        north, east = _offsets_to_end(readings.gdlat, readings.long)
        frame["distance_to_go_m"] = np.hypot(north, east)
        frame["deviation_m"] = frame["ground_m"] - mean
        frame.insert(0, "trajectory", np.int64(k))
        for name, value in key.items():
            frame[name] = value  # the key columns go first below
        frames.append(frame)
    table = pd.concat(frames, ignore_index=True)
    keys = [c for c in KEY_COLUMNS if c in table.columns]
    table = table[[*keys, *SENSOR_COLUMNS]]
    table.attrs["mean_surface_m"] = mean
    return table


def _offsets_to_end(lat: Sequence[float] | np.ndarray, lon: Sequence[float] | np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """North and east offsets (m) of each point from the last (the trajectory's end)."""
    lat_a, lon_a = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
    if lat_a.size == 0:
        return lat_a, lon_a
    return tangent_offsets(lat_a, lon_a, float(lat_a[-1]), float(lon_a[-1]))
