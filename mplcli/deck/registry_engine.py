"""Deck variables the trajectory engine adds beyond the seed's decks.

Kept apart from :mod:`mplcli.deck.registry` so the engine can declare what it reads (for
example a named atmosphere model) without editing the core registry; the registry merges
these in and rejects duplicates.
"""

from __future__ import annotations

from mplcli.deck.variables import OUTPUT, REAL, STRING, Var

_SECTION = "Atmosphere and winds"
_TERRAIN = "Terrain"

EXTRA_VARS: list[Var] = [
    Var("atmos", STRING, 1, "-", "",
        "atmosphere model: 'tables' (prest/atemt/denkt), 'glenn' (NASA Glenn simple Mars "
        "model), 'exponential' (atmrho0, atmhs, atmtem) or 'none' (vacuum); empty follows "
        "npc(5): 6 tables, 0 none", _SECTION),
    Var("gasr", REAL, 1, "J/(kg K)", 188.92,
        "gas constant of the atmosphere (CO2: 8.314462618 / 0.0440095): rho = p / (gasr T)",
        _SECTION),
    Var("gasgam", REAL, 1, "-", 1.29,
        "ratio of specific heats: speed of sound sqrt(gasgam gasr T)", _SECTION),
    Var("atmrho0", REAL, 1, "kg/m^3", 0.016,
        "exponential model: density at gdalt = 0", _SECTION),
    Var("atmhs", REAL, 1, "m", 11300.0,
        "exponential model: density scale height (0 or less: constant density)", _SECTION),
    Var("atmtem", REAL, 1, "K", 220.0,
        "exponential model: temperature (for pressure and speed of sound)", _SECTION),
    Var("parrho", REAL, 1, "kg/m^3", 0.01319,
        "parachute inflation model: reference density rho_ref; the diameter grows at "
        "d(diamp1)/dt = V sqrt(rho / rho_ref) / parif(1) (the equivalent airspeed over "
        "parif); default: Mars-GRAM mean surface density", "Aerodynamics and parachute"),
    Var("terrain", STRING, 1, "-", "flat",
        "the ground under the vehicle (first event only), which hagl is measured from: "
        "'flat' (the default: the flat ground at altref), 'flat level=H' (H m above the "
        "spheroid), 'synthetic [seed=N] [setting=value ...]' (the seeded synthetic "
        "landing site), 'megdr FILE lat=S,N lon=W,E [offset=M]' (a MOLA MEGDR window, "
        "the areoid M m above the spheroid) or 'grid FILE.npz [offset=M]' (a "
        "latitude/longitude or north/east grid file); files relative to the deck file. "
        "Falling through the ground (hagl through 0) before the final event stops the run "
        "with status impact", _TERRAIN),
    Var("hagl", REAL, 1, "m", None,
        "height above the local ground: gdalt minus the terrain's height above the "
        "spheroid at gdlat, long (the terrain input; bilinear in a grid, NaN outside it)",
        "Output variables (usable as event criteria)", OUTPUT),
]  # fmt: skip
