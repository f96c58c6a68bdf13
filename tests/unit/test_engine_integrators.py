"""The error-controlled integration codes npc(2) = 4 and 5 (relative tolerance 1e-7, 1e-6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mplcli.deck import parse_text
from mplcli.engine import fly

MU = 4.282837e13
R = 3389500.0


def orbit(npc2: int) -> str:
    r0 = R + 400e3
    a = r0 / (1 - 0.05)
    v0 = math.sqrt(MU * (2 / r0 - 1 / a))
    period = 2 * math.pi * math.sqrt(a**3 / MU)
    return f"""
 $search
 $
 $gendat
  event = 1, 0.0, npc(2) = {npc2}, npc(3) = 4, npc(4) = 2, npc(16) = 1, npc(5) = 0,
  re = {R}, rp = {R}, mu = {MU}, omega = 0.0, go = 3.71, wgtsg = 3710.0, altmin = -1.0e7,
  maxtim = 1.0e6, altmax = 1.0e8, gdlat = 0.0, long = 0.0, gdalt = 400000.0,
  velr = {v0!r}, azvelr = 60.0, gammar = 0.0, dt = 2.0, pinc = 100000.0,
 $
 $gendat
  event = 2, 0.0, critr = 'time', value = {period!r}, endprb = 1,
 $
"""


@pytest.mark.parametrize("npc2,tol", [(4, 1e-6), (5, 1e-4)])
def test_looser_tolerances_keep_an_orbit_with_fewer_steps(npc2: int, tol: float) -> None:
    tight = fly(parse_text(orbit(2), "tight.inp"))
    loose = fly(parse_text(orbit(npc2), "loose.inp"))
    assert loose.status == tight.status == "ok"
    pos = np.array([loose.final[n] - tight.final[n] for n in ("xi", "yi", "zi")])
    vel = np.array([loose.final[n] - tight.final[n] for n in ("vxi", "vyi", "vzi")])
    r = np.linalg.norm([tight.final[n] for n in ("xi", "yi", "zi")])
    v = np.linalg.norm([tight.final[n] for n in ("vxi", "vyi", "vzi")])
    assert np.linalg.norm(pos) / r < tol and np.linalg.norm(vel) / v < tol
    assert loose.rk4_calls < tight.rk4_calls
