"""The terrain a deck names: the text of its ``terrain`` input, parsed and loaded.

:func:`parse_terrain` reads the text (words separated by blanks; the kind and the keys
are case-insensitive, a file name keeps its case) into a :class:`TerrainSpec`;
:func:`load_terrain` builds the terrain it names (the engine packs it for the kernel, see
:mod:`mplcli.engine.ground`). The forms:

- ``flat`` (or empty, the default): the flat ground at the deck's ``altref`` (no terrain
  object: the engine reads ``altref``);
- ``flat level=H``: the flat ground ``H`` m above the deck's spheroid;
- ``synthetic [seed=N] [name=value ...]``: :func:`.synthetic_terrain` with seed ``N``
  (default 0) and those :class:`.SyntheticSettings` (``rms_slope_deg=3``,
  ``datum_m=2400``, ...; the others at their defaults);
- ``megdr FILE lat=S,N lon=W,E [offset=M]``: the window of a MOLA MEGDR (the label, or an
  image with an attached one) covering geodetic latitudes ``S`` to ``N`` and east
  longitudes ``W`` to ``E`` (:func:`.read_megdr`), the areoid ``M`` m above the deck's
  spheroid (default 0);
- ``grid FILE.npz [offset=M]``: a grid saved with :func:`numpy.savez`: ``heights_m``
  (m, shape ``(n1, n2)``) with either ``lat_deg`` (``n1``) and ``lon_deg`` (``n2``), a
  latitude/longitude grid (geodetic, or planetocentric if the file holds
  ``planetocentric = 1``), or ``north_m``, ``east_m``, ``lat0_deg`` and ``lon0_deg``, a
  grid in north/east metres around that centre; ``spheroid_offset_m``, if present, is the
  height of the heights' reference above the deck's spheroid (``offset=M`` replaces it).

A file name is relative to the directory of the deck file that sets the input. Every
error is an :class:`MplcliError` saying what was expected; the deck's compiler adds the
file and line. Loaded terrains are kept (a few, keyed by the text and the file's size and
modification time), so compiling a deck again does not rebuild or re-read its terrain.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mplcli.environment.geodesy import RE_M, RP_M
from mplcli.environment.terrain.grid import (
    FlatTerrain,
    LatLonGridTerrain,
    LocalGridTerrain,
    Terrain,
)
from mplcli.environment.terrain.megdr import read_megdr
from mplcli.environment.terrain.synthetic import SyntheticSettings, synthetic_terrain
from mplcli.errors import MplcliError

#: The kinds of terrain a deck may name, and the form each takes (for error messages).
FORMS = {
    "flat": "flat [level=H]",
    "synthetic": "synthetic [seed=N] [setting=value ...]",
    "megdr": "megdr FILE lat=S,N lon=W,E [offset=M]",
    "grid": "grid FILE.npz [offset=M]",
}
_KEYS = {
    "flat": {"level"},
    "synthetic": {"seed"} | {f.name for f in dataclasses.fields(SyntheticSettings)},
    "megdr": {"lat", "lon", "offset"},
    "grid": {"offset"},
}
_REQUIRED = {"megdr": ("lat", "lon")}
_LATLON_KEYS = ("lat_deg", "lon_deg", "heights_m")
_LOCAL_KEYS = ("north_m", "east_m", "heights_m", "lat0_deg", "lon0_deg")


@dataclass(frozen=True)
class TerrainSpec:
    """A parsed ``terrain`` input: its kind (:data:`FORMS`), the file it names (resolved,
    or None) and its ``key=value`` options (keys lower case, values as written)."""

    kind: str
    path: str | None = None
    options: tuple[tuple[str, str], ...] = ()

    @property
    def is_default(self) -> bool:
        """True for the flat ground at ``altref`` (no terrain to load)."""
        return self.kind == "flat" and not self.options

    def option(self, key: str) -> str | None:
        return dict(self.options).get(key)


def _expected() -> str:
    return "expected one of: " + "; ".join(f"'{form}'" for form in FORMS.values())


def parse_terrain(text: str, base_dir: str | Path = ".") -> TerrainSpec:
    """Parse the text of a ``terrain`` input (module docstring); a file name is resolved
    against ``base_dir`` and must exist. Raises :class:`MplcliError` saying what was
    expected."""
    words = str(text).split()
    if not words:
        return TerrainSpec("flat")
    kind = words[0].lower()
    if kind not in FORMS:
        raise MplcliError(f"unknown terrain kind {words[0]!r}: {_expected()}")
    form = f"'{FORMS[kind]}'"
    rest = words[1:]
    path: str | None = None
    if kind in ("megdr", "grid"):
        if not rest or "=" in rest[0]:
            raise MplcliError(f"{kind} needs a file name: expected {form}")
        file = Path(rest[0])
        resolved = file if file.is_absolute() else Path(base_dir) / file
        if not resolved.is_file():
            raise MplcliError(f"terrain file {str(resolved)!r} does not exist (expected {form})")
        if kind == "grid" and resolved.suffix.lower() != ".npz":
            raise MplcliError(f"grid file {rest[0]!r} is not an .npz file (expected {form})")
        path = str(resolved)
        rest = rest[1:]
    options: dict[str, str] = {}
    for word in rest:
        key, eq, value = word.partition("=")
        key = key.lower()
        if not eq or not key or not value:
            raise MplcliError(f"{word!r} is not key=value: expected {form}")
        if key not in _KEYS[kind]:
            known = ", ".join(sorted(_KEYS[kind]))
            raise MplcliError(f"{kind} takes no {key!r} (it takes {known}): expected {form}")
        if key in options:
            raise MplcliError(f"{key!r} is given twice: expected {form}")
        options[key] = value
    for key in _REQUIRED.get(kind, ()):
        if key not in options:
            raise MplcliError(f"{kind} needs {key}=...: expected {form}")
    spec = TerrainSpec(kind, path, tuple(sorted(options.items())))
    values = _values(spec)  # the numbers are checked here, before any file is read
    if kind == "synthetic":
        values.pop("seed", None)
        SyntheticSettings(**values)  # type: ignore[arg-type]
    return spec


def _number(spec: TerrainSpec, key: str) -> float:
    text = spec.option(key)
    try:
        value = float(str(text))
    except ValueError:
        raise MplcliError(f"{key}={text}: expected a number") from None
    if not np.isfinite(value):
        raise MplcliError(f"{key}={text}: expected a finite number")
    return value


def _pair(spec: TerrainSpec, key: str) -> tuple[float, float]:
    text = str(spec.option(key))
    parts = text.split(",")
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise MplcliError(f"{key}={text}: expected two numbers, {key}=LOW,HIGH") from None
    if not (np.isfinite(low) and np.isfinite(high)):
        raise MplcliError(f"{key}={text}: expected two finite numbers")
    return low, high


def _values(spec: TerrainSpec) -> dict[str, object]:
    """The options of ``spec`` as numbers (the seed an integer; ``lat``, ``lon`` pairs)."""
    out: dict[str, object] = {}
    for key, text in spec.options:
        if key in ("lat", "lon"):
            out[key] = _pair(spec, key)
        elif key == "seed":
            try:
                out[key] = int(text)
            except ValueError:
                raise MplcliError(f"seed={text}: expected an integer") from None
            if out[key] < 0:  # type: ignore[operator]
                raise MplcliError(f"seed={text}: expected a non-negative integer")
        else:
            out[key] = _number(spec, key)
    return out


def load_terrain(spec: TerrainSpec, re: float = RE_M, rp: float = RP_M) -> Terrain | None:
    """The terrain ``spec`` names, on the spheroid ``re``, ``rp`` (the deck's: its grids
    take the deck's geodetic latitudes); None for the default flat ground at ``altref``.

    Raises :class:`MplcliError` for a file that cannot be read as the kind says (naming
    the file and what was expected) or settings out of range.
    """
    if spec.is_default:
        return None
    stamp = None
    if spec.path is not None:
        st = Path(spec.path).stat()
        stamp = (st.st_size, st.st_mtime_ns)
    return _load(spec, float(re), float(rp), stamp)


@functools.lru_cache(maxsize=4)
def _load(spec: TerrainSpec, re: float, rp: float, stamp: tuple[int, int] | None) -> Terrain:
    del stamp  # part of the cache key only: a rewritten file is read again
    values = _values(spec)
    if spec.kind == "flat":
        return FlatTerrain(float(values["level"]))  # type: ignore[arg-type]
    if spec.kind == "synthetic":
        seed = int(values.pop("seed", 0))  # type: ignore[call-overload]
        site = synthetic_terrain(SyntheticSettings(**values), seed)  # type: ignore[arg-type]
        return dataclasses.replace(site, grid=dataclasses.replace(site.grid, re=re, rp=rp))
    assert spec.path is not None
    if spec.kind == "megdr":
        return read_megdr(
            spec.path,
            values["lat"],  # type: ignore[arg-type]
            values["lon"],  # type: ignore[arg-type]
            float(values.get("offset", 0.0)),  # type: ignore[arg-type]
            re,
            rp,
        )
    return _read_grid(spec.path, values.get("offset"), re, rp)  # type: ignore[arg-type]


def _read_grid(path: str, offset: float | None, re: float, rp: float) -> Terrain:
    """A grid file (module docstring) as a latitude/longitude or a local grid."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except (OSError, ValueError) as exc:
        raise MplcliError(f"{path}: not a readable .npz file ({exc})") from None
    expected = (
        f"expected the arrays {', '.join(_LATLON_KEYS)} (a latitude/longitude grid) or "
        f"{', '.join(_LOCAL_KEYS)} (a north/east grid)"
    )

    def floats(key: str) -> np.ndarray:
        a = arrays[key]
        if a.dtype.kind not in "iuf":
            raise MplcliError(f"{path}: {key} holds {a.dtype} values, not numbers; {expected}")
        return np.asarray(a, dtype=np.float64)

    def scalar(key: str) -> float:
        a = floats(key)
        if a.size != 1:
            raise MplcliError(f"{path}: {key} must be one number, not shape {a.shape}")
        return float(a.reshape(()))

    if offset is None:
        offset = scalar("spheroid_offset_m") if "spheroid_offset_m" in arrays else 0.0
    if all(k in arrays for k in _LATLON_KEYS):
        pc = scalar("planetocentric") if "planetocentric" in arrays else 0.0
        return LatLonGridTerrain(
            lat_deg=floats("lat_deg"),
            lon_deg=floats("lon_deg"),
            heights_m=floats("heights_m"),
            spheroid_offset_m=float(offset),
            planetocentric=pc != 0.0,
            source=path,
            re=re,
            rp=rp,
        )
    if all(k in arrays for k in _LOCAL_KEYS):
        return LocalGridTerrain(
            north_m=floats("north_m"),
            east_m=floats("east_m"),
            heights_m=floats("heights_m"),
            lat0_deg=scalar("lat0_deg"),
            lon0_deg=scalar("lon0_deg"),
            spheroid_offset_m=float(offset),
            source=path,
            re=re,
            rp=rp,
        )
    raise MplcliError(f"{path}: holds {', '.join(sorted(arrays)) or 'no arrays'}; {expected}")
