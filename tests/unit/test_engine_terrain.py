"""Flying over terrain: the deck's terrain input, the hagl output and events on it.

The default flat ground (no terrain input, ``'flat'``, or ``'flat level=altref'``) flies
every deck bit for bit as before; hagl is gdalt minus the ground's height above the
spheroid, which the kernel interpolates as the terrain classes do (exact on a plane); an
event on hagl lands on its value; a bad terrain input is one clear error naming the deck
file and line and what was expected.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mplcli.commands.bench_engine import random_params
from mplcli.deck import load_deck, parse_text, with_overrides
from mplcli.engine import compile_deck, fly, fly_batch
from mplcli.engine import layout as L
from mplcli.engine.integrator import MISC_NAMES
from mplcli.environment.geodesy import tangent_offsets
from mplcli.environment.terrain import read_megdr
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.errors import DeckError, MplcliError

ROOT = Path(__file__).resolve().parents[2]
MPL = ROOT / "mplcli" / "data" / "decks" / "mpl.inp"
DECKS = [MPL, ROOT / "decks" / "generic.inp", ROOT / "decks" / "baseline.inp"]
LAT0, LON0 = -15.8384, 93.8023  # the MPL target
_KEEP = [i for i, name in enumerate(MISC_NAMES) if name != "guidance_seconds"]


def _arrays(result) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    return [result.records, result.offsets, result.final, result.misc[:, _KEEP],
            result.event_time, result.event_state, result.event_row, result.guidance]  # fmt: skip


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("path", DECKS, ids=lambda p: p.name)
def test_the_default_flat_ground_flies_every_deck_bit_for_bit(path: Path) -> None:
    deck = load_deck(str(path))
    base = compile_deck(deck)
    altref = base.value("altref") if (base.events[0].number, "altref", None) in base.column else 0.0
    params = random_params(base, 3, 4, seed=5)
    flown = _arrays(fly_batch(base, params))
    for text in ("flat", "", f"flat level={altref!r}"):
        program = compile_deck(with_overrides(deck, [f"terrain='{text}'"]))
        other = _arrays(fly_batch(program, params))
        assert all(_same_bits(a, b) for a, b in zip(flown, other, strict=True)), text


def test_hagl_on_a_flat_ground_is_gdalt_minus_its_level_exactly() -> None:
    deck = load_deck(str(MPL))
    columns = fly(compile_deck(deck)).columns
    assert np.all(np.isfinite(columns["hagl"]))
    assert _same_bits(columns["hagl"], columns["gdalt"] - 2500.0)  # altref
    low = fly(compile_deck(with_overrides(deck, ["terrain='flat level=2437.5'"]))).columns
    assert _same_bits(low["hagl"], low["gdalt"] - 2437.5)
    assert _same_bits(low["gdalt"], columns["gdalt"])  # the ground changes no trajectory


# ------------------------------------------------------------------ grid terrains


def _plane_latlon(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    return 2500.0 + 400.0 * (lat - LAT0) - 250.0 * (lon - LON0)


def _plane_local(north: np.ndarray, east: np.ndarray) -> np.ndarray:
    return 2450.0 + 0.02 * north - 0.015 * east


def _write_latlon(tmp_path: Path, offset: float = 0.0) -> Path:
    lat = np.linspace(-16.2, -15.5, 36)
    lon = np.concatenate([np.linspace(93.4, 93.9, 21), np.linspace(93.95, 94.3, 8)])  # uneven
    heights = _plane_latlon(lat[:, None], lon[None, :]) - offset
    path = tmp_path / "plane.npz"
    np.savez(path, lat_deg=lat, lon_deg=lon, heights_m=heights, spheroid_offset_m=offset)
    return path


def _write_local(tmp_path: Path) -> Path:
    axis = np.linspace(-40000.0, 40000.0, 81)
    heights = _plane_local(axis[:, None], axis[None, :])
    path = tmp_path / "local.npz"
    np.savez(path, north_m=axis, east_m=axis, heights_m=heights, lat0_deg=LAT0, lon0_deg=LON0)
    return path


def _fly_over(text: str, *overrides: str):  # type: ignore[no-untyped-def]
    deck = with_overrides(load_deck(str(MPL)), [f"terrain='{text}'", *overrides])
    return fly(compile_deck(deck))


def test_hagl_over_a_tilted_plane_grid_is_gdalt_minus_the_plane(tmp_path: Path) -> None:
    path = _write_latlon(tmp_path, offset=-800.0)
    c = _fly_over(f"grid {path}").columns
    ground = _plane_latlon(c["gdlat"], c["long"])
    assert np.all(np.isfinite(c["hagl"]))
    np.testing.assert_allclose(c["hagl"], c["gdalt"] - ground, rtol=0.0, atol=1e-7)


def test_hagl_over_a_north_east_plane_grid_is_gdalt_minus_the_plane(tmp_path: Path) -> None:
    c = _fly_over(f"grid {_write_local(tmp_path)}").columns
    north, east = tangent_offsets(c["gdlat"], c["long"], LAT0, LON0)
    np.testing.assert_allclose(c["hagl"], c["gdalt"] - _plane_local(north, east), atol=1e-7)


def test_the_kernels_ground_is_the_terrain_models(tmp_path: Path) -> None:
    """A rough synthetic site and a MEGDR window (planetocentric latitudes, the areoid's
    offset) give the ground the terrain classes compute, to rounding."""
    text = "synthetic seed=11 size_m=12000 spacing_m=40 rms_slope_deg=4"
    site = load_terrain(parse_terrain(text))
    assert site is not None
    c = _fly_over(text).columns
    inside = np.isfinite(c["hagl"])
    assert 0 < inside.sum() < len(inside)  # the patch covers the end of the flight only
    ground = site.height_above_spheroid_m(c["gdlat"][inside], c["long"][inside])
    np.testing.assert_allclose(c["hagl"][inside], c["gdalt"][inside] - ground, atol=1e-7)

    label = _write_megdr(tmp_path)
    megdr = f"megdr {label.name} lat=-16.5,-15.2 lon=93.2,94.4 offset=1234.5"
    deck_path = tmp_path / "mpl.inp"
    deck_path.write_text(MPL.read_text().replace(
        "  altref = 2500.0,", f"  altref = 2500.0,\n  terrain = '{megdr}',"
    ))  # fmt: skip
    for name in ("mpl_init.dat", "mpl_bank.dat", "mpl_firewire.dat", "mpl_thrust.dat"):
        (tmp_path / name).write_text((MPL.parent / name).read_text())
    c = fly(compile_deck(load_deck(str(deck_path)))).columns
    window = read_megdr(label, (-16.5, -15.2), (93.2, 94.4), 1234.5)
    ground = window.height_above_spheroid_m(c["gdlat"], c["long"])
    assert np.all(np.isfinite(c["hagl"]))
    np.testing.assert_allclose(c["hagl"], c["gdalt"] - ground, atol=1e-6)


def _write_megdr(tmp_path: Path) -> Path:
    """A 4 ppd MEGDR tile of 10 x 10 degrees around the MPL site: a sloping pattern."""
    ppd, north, west, n = 4.0, -10.0, 90.0, 40
    rows, cols = np.mgrid[0:n, 0:n]
    (2000 + 7 * rows - 5 * cols).astype(">i2").tofile(tmp_path / "SITE.IMG")
    image = {"LINES": n, "LINE_SAMPLES": n, "SAMPLE_TYPE": "MSB_INTEGER", "SAMPLE_BITS": 16,
             "SCALING_FACTOR": 0.5, "OFFSET": -1000.0}  # fmt: skip
    projection = {
        "MAP_RESOLUTION": f"{ppd} <PIXEL/DEG>",
        "MAXIMUM_LATITUDE": f"{north} <DEG>", "MINIMUM_LATITUDE": f"{north - n / ppd} <DEG>",
        "WESTERNMOST_LONGITUDE": f"{west} <DEG>",
        "EASTERNMOST_LONGITUDE": f"{west + n / ppd} <DEG>",
        "LINE_PROJECTION_OFFSET": f"{north * ppd - 0.5} <PIXEL>",
        "SAMPLE_PROJECTION_OFFSET": f"{(180.0 - west) * ppd - 0.5} <PIXEL>",
        "CENTER_LONGITUDE": "180.0 <DEG>",
    }  # fmt: skip
    body = ['PDS_VERSION_ID = "PDS3"', f"RECORD_BYTES = {2 * n}", '^IMAGE = "SITE.IMG"',
            "OBJECT = IMAGE", *(f"  {k} = {v}" for k, v in image.items()), "END_OBJECT = IMAGE",
            "OBJECT = IMAGE_MAP_PROJECTION", *(f"  {k} = {v}" for k, v in projection.items()),
            "END_OBJECT = IMAGE_MAP_PROJECTION", "END", ""]  # fmt: skip
    label = tmp_path / "SITE.LBL"
    label.write_text("\r\n".join(body), encoding="ascii")
    return label


# ------------------------------------------------------------------ events on hagl


def test_an_event_on_hagl_fires_at_its_height(tmp_path: Path) -> None:
    """The MPL deck's jettison (event 250, gdalt = 3500: 1000 m above its 2500 m surface)
    on hagl = 1000: over the flat ground at altref at the same instant to the crossing
    tolerance; over the tilted plane where the plane is 1000 m below the vehicle."""
    on_gdalt = fly(compile_deck(load_deck(str(MPL))))
    on_hagl = _fly_over("flat", "critr@250='hagl'", "value@250=1000.0")
    assert on_hagl.status == "ok"
    assert on_hagl.event(250).time == pytest.approx(on_gdalt.event(250).time, abs=1e-8)
    row = on_hagl.event(250).row
    assert abs(on_hagl.columns["hagl"][row] - 1000.0) < 1e-6

    tilted = _fly_over(f"grid {_write_latlon(tmp_path)}", "critr@250='hagl'", "value@250=1000.0")
    c = tilted.columns
    row = tilted.event(250).row
    height = c["gdalt"][row] - _plane_latlon(c["gdlat"][row], c["long"][row])
    assert tilted.status == "ok"
    assert abs(c["hagl"][row] - 1000.0) < 1e-6
    assert abs(height - 1000.0) < 1e-6
    assert abs(tilted.event(250).time - on_gdalt.event(250).time) > 1e-3  # the ground moved


# ------------------------------------------------------------------ errors


def _deck_text(terrain_line: str, later: str = "") -> str:
    return f"""
 $search
 $
 $gendat
  event = 1, 0.0,
  npc(3) = 4, npc(4) = 2, npc(16) = 1, npc(5) = 0,
  wgtsg = 3710.0, maxtim = 100.0, gdlat = {LAT0}, long = {LON0}, altref = 2500.0,
  gdalt = 4000.0, velr = 10.0, gammar = -90.0, dt = 0.1, pinc = 1.0,
{terrain_line}
 $
 $gendat
  event = 2, 0.0, critr = 'hagl', value = 1000.0, endprb = 1,
{later}
 $
"""


#: The line of _deck_text that holds the terrain input.
_TERRAIN_LINE = _deck_text("@").splitlines().index("@") + 1


def test_an_event_on_hagl_in_a_small_deck() -> None:
    tr = fly(compile_deck(parse_text(_deck_text(""), "t.inp")))
    assert tr.status == "ok"
    assert tr.final["hagl"] == pytest.approx(1000.0, abs=1e-6)
    assert tr.final["gdalt"] == pytest.approx(3500.0, abs=1e-6)


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("terrain = 'hills',", "unknown terrain kind 'hills': expected one of: 'flat"),
        ("terrain = 'grid missing.npz',", "missing.npz' does not exist"),
        ("terrain = 'grid',", "grid needs a file name: expected 'grid FILE.npz"),
        ("terrain = 'flat level=low',", "level=low: expected a number"),
        ("terrain = 'flat height=3',", "flat takes no 'height' (it takes level)"),
        ("terrain = 'synthetic seed=-1',", "seed=-1: expected a non-negative integer"),
        ("terrain = 'synthetic hurst=1.5',", "hurst = 1.5 must be in (0, 1)"),
        ("terrain = 'megdr SITE.LBL lon=93,94',", "megdr needs lat=...: expected 'megdr FILE"),
        ("terrain = 'megdr SITE.LBL lat=1 lon=93,94',", "lat=1: expected two numbers"),
        ("terrain = 7,", "'terrain' takes a string"),
    ],
)
def test_a_bad_terrain_input_names_the_file_line_and_what_was_expected(
    tmp_path: Path, line: str, expected: str
) -> None:
    (tmp_path / "SITE.LBL").write_text("not a label")
    path = tmp_path / "bad.inp"
    path.write_text(_deck_text(line))
    with pytest.raises(DeckError) as err:
        load_deck(str(path))
    message = str(err.value)
    assert f"{path}:{_TERRAIN_LINE}:" in message, message
    assert expected in message, message


def test_a_terrain_file_that_cannot_be_read_is_named_with_the_decks_line(tmp_path: Path) -> None:
    np.savez(tmp_path / "odd.npz", x=np.arange(3.0))
    (tmp_path / "text.npz").write_text("not a zip file")
    bent = {"lat_deg": [1.0, 0.0], "lon_deg": [0.0, 1.0], "heights_m": np.ones((2, 2))}
    np.savez(tmp_path / "bent.npz", **bent)
    cases = {
        "odd.npz": "expected the arrays lat_deg, lon_deg, heights_m",
        "text.npz": "not a readable .npz file",
        "bent.npz": "lat_deg must be strictly ascending",
    }
    for name, expected in cases.items():
        path = tmp_path / f"deck_{name}.inp"
        path.write_text(_deck_text(f"  terrain = 'grid {name}',"))
        deck = load_deck(str(path))  # the file exists: the deck reads
        with pytest.raises(DeckError) as err:
            compile_deck(deck)  # the engine loads it
        message = str(err.value)
        assert f"{path}:{_TERRAIN_LINE}:" in message, message
        assert f"terrain = 'grid {name}'" in message, message
        assert expected in message, message


def test_terrain_is_a_first_event_input() -> None:
    text = _deck_text("", later="  terrain = 'flat level=2400',")
    with pytest.raises(MplcliError, match="terrain .* can only be set at the first event"):
        compile_deck(parse_text(text, "t.inp"))


def test_the_ground_goes_into_the_settings_and_the_pool(tmp_path: Path) -> None:
    """The default adds nothing; a grid's axes and heights follow the tables in the pool
    and change the structure digest."""
    deck = load_deck(str(MPL))
    base = compile_deck(deck)
    assert base.arrays["s0"][L.S_TRNKIND] == L.TRN_ALTREF
    grid = compile_deck(with_overrides(deck, [f"terrain='grid {_write_latlon(tmp_path)}'"]))
    s0 = grid.arrays["s0"]
    assert s0[L.S_TRNKIND] == L.TRN_LATLON
    assert int(s0[L.S_TRNX]) == base.arrays["pool"].size
    assert grid.arrays["pool"].size == base.arrays["pool"].size + 36 + 29 + 36 * 29
    assert grid.structure_digest != base.structure_digest
