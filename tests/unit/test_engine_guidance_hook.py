"""The closed-loop guidance hook of the flight loop and the relative Euler-angle steering.

The guidance laws themselves live in :mod:`mplcli.engine.guidance` (tested elsewhere);
these tests check what the loop does around them: when cycles run, what state the law
sees (navigation bias and noise), what its commands do, that its memory comes back, and
that a deck without a law flies exactly as before. Where a test needs a law that records
what it is handed, it replaces ``guide`` in a child process with numba disabled (the
loop is then plain Python and calls the module's ``guide`` by name).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mplcli.deck import load_deck, parse_text
from mplcli.deck.overrides import with_overrides
from mplcli.engine import fly, fly_batch
from mplcli.engine.frames import body_to_ned, euler_for_thrust
from mplcli.engine.stepping import unit_normal, unit_uniform
from mplcli.errors import MplcliError

MU = 4.282837e13
R = 3389500.0
GO = 3.71
MASS = 1000.0  # wgtsg / go
DEG = math.pi / 180.0
MPL = Path(__file__).resolve().parents[2] / "decks" / "mpl.inp"


def hover_deck(
    thrust: float, yaw: float, pitch: float, roll: float, t_end: float, extra: str = ""
) -> str:
    """A vehicle at rest 1000 m above a spherical, airless, non-rotating planet, engine 1
    on at constant thrust (no mass flow) pointed by relative Euler angles; pi1t = -90
    (thrust along +z_b, as in the MPL deck)."""
    return f"""
 $search
 $
 $gendat
  event = 1, 0.0, npc(2) = 1, npc(3) = 4, npc(4) = 2, npc(16) = 1, npc(5) = 0,
  re = {R}, rp = {R}, mu = {MU}, omega = 0.0, go = {GO},
  wgtsg = {MASS * GO!r}, altmin = -1.0e7, maxtim = 1.0e6, gdlat = 10.0, long = 20.0,
  gdalt = 1000.0, velr = 0.0, azvelr = 0.0, gammar = 0.0, dt = 0.05, pinc = 1.0,
  iengmf(1) = 1, iwpf(1) = 0, ispv(1) = 0.0, iguid(1) = 2,
  yawpc(1) = {yaw!r}, pitpc(1) = {pitch!r}, rolpc(1) = {roll!r},
{extra}
 $
 $tab
  table = 'tvc1t', 0, {thrust!r},
 $
 $tab
  table = 'pi1t', 0, -90.0,
 $
 $gendat
  event = 2, 0.0, critr = 'time', value = {t_end!r}, endprb = 1,
 $
"""


def weight_at(alt: float) -> float:
    return MASS * MU / (R + alt) ** 2


# --- relative Euler angles ---------------------------------------------------------------


def test_euler_for_thrust_points_the_thrust_where_asked() -> None:
    rng = np.random.default_rng(7)
    for _ in range(500):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        p, y = rng.uniform(-180.0, 180.0, 2)
        if rng.random() < 0.2:
            p, y = float(rng.choice([-90.0, 180.0, 0.0, 90.0])), 0.0
        yaw, pitch, roll = euler_for_thrust(*(2.5 * u), p, y)
        assert -90.0 <= pitch <= 90.0 and 0.0 <= yaw < 360.0 and -180.0 < roll <= 180.0
        body = (math.cos(p * DEG) * math.cos(y * DEG), math.cos(p * DEG) * math.sin(y * DEG),
                -math.sin(p * DEG))  # fmt: skip
        trig = [f(a * DEG) for a in (yaw, pitch, roll) for f in (math.cos, math.sin)]
        got = np.array(body_to_ned(*trig, *body))
        assert np.abs(got - u).max() < 1e-12


def test_body_axes_follow_the_documented_convention() -> None:
    # yaw 90 (east), pitch 30 up: the nose points east and up
    trig = [f(a * DEG) for a in (90.0, 30.0, 0.0) for f in (math.cos, math.sin)]
    nose = body_to_ned(*trig, 1.0, 0.0, 0.0)
    assert nose == pytest.approx((0.0, math.cos(30 * DEG), -math.sin(30 * DEG)), abs=1e-15)
    # roll 90 about the nose (yaw 0, pitch 0): the right wing y_b points down
    trig = [f(a * DEG) for a in (0.0, 0.0, 90.0) for f in (math.cos, math.sin)]
    assert body_to_ned(*trig, 0.0, 1.0, 0.0) == pytest.approx((0.0, 0.0, 1.0), abs=1e-15)


def test_vertical_thrust_equal_to_the_weight_hovers() -> None:
    yaw, pitch, roll = euler_for_thrust(0.0, 0.0, -1.0, -90.0, 0.0)
    tr = fly(parse_text(hover_deck(weight_at(1000.0), yaw, pitch, roll, 60.0), "hover.inp"))
    assert tr.status == "ok"
    assert np.abs(tr.columns["gdalt"] - 1000.0).max() < 1e-6
    assert np.abs(tr.columns["velr"]).max() < 1e-8
    # the same thrust pointed down by the default attitude (roll 0): falls at 2 g
    tr = fly(parse_text(hover_deck(weight_at(1000.0), 0.0, 0.0, 0.0, 5.0), "down.inp"))
    g = MU / (R + 1000.0) ** 2
    assert tr.final["wr"] == pytest.approx(2.0 * g * 5.0, rel=1e-4)


@pytest.mark.parametrize("tilt,azimuth", [(10.0, 30.0), (25.0, 200.0)])
def test_tilted_thrust_gives_the_horizontal_acceleration(tilt: float, azimuth: float) -> None:
    st, ct = math.sin(tilt * DEG), math.cos(tilt * DEG)
    u = (st * math.cos(azimuth * DEG), st * math.sin(azimuth * DEG), -ct)
    yaw, pitch, roll = euler_for_thrust(*u, -90.0, 0.0)
    t_end = 10.0
    tr = fly(parse_text(hover_deck(weight_at(1000.0) / ct, yaw, pitch, roll, t_end), "tilt.inp"))
    a = MU / (R + 1000.0) ** 2 * math.tan(tilt * DEG)
    # the vehicle moves about 0.5 a t^2 < 120 m: the local vertical turns by < 4e-5 rad
    assert tr.final["ur"] == pytest.approx(a * t_end * math.cos(azimuth * DEG), abs=2e-3 * a)
    assert tr.final["vr"] == pytest.approx(a * t_end * math.sin(azimuth * DEG), abs=2e-3 * a)
    assert abs(tr.final["wr"]) < 2e-3 * a * t_end
    assert tr.final["gdalt"] == pytest.approx(1000.0, abs=0.05)


def test_iguid1_takes_only_0_or_2() -> None:
    text = hover_deck(100.0, 0.0, 0.0, 0.0, 1.0).replace("iguid(1) = 2", "iguid(1) = 1")
    with pytest.raises(MplcliError, match=r"iguid\(1\) = 1: expected 0 .* or 2"):
        fly(parse_text(text, "bad.inp"))


# --- the hook without a law ----------------------------------------------------------------


def test_guidance_inputs_without_a_law_change_nothing() -> None:
    deck = load_deck(str(MPL))
    plain = fly_batch(deck)
    extra = with_overrides(
        deck,
        ["guidhz=7.5", "navb(1)=10.0,-5.0,3.0,0.5,0.1,-0.2", "navs(1)=1.0,1.0,1.0,0.1,0.1,0.1",
         "navsd=12345", "gpar(1)=1.0,2.0,3.0", "guidm@250=0"],
    )  # fmt: skip
    with_inputs = fly_batch(extra)
    assert np.array_equal(plain.records, with_inputs.records)
    assert np.array_equal(plain.final, with_inputs.final)
    assert np.array_equal(plain.misc, with_inputs.misc, equal_nan=True)
    assert with_inputs.guidance_cycles.tolist() == [0]
    assert not with_inputs.guidance.any() and with_inputs.guidance.shape == (1, 32)


@pytest.mark.parametrize(
    "bad,message",
    [("guidhz=0", r"guidhz@1 must be positive \(trajectory 0 has 0.0\)"),
     ("guidm=-2", r"guidm@1 must be a non-negative integer \(trajectory 0 has -2.0\)"),
     ("navsd=-3", "navsd@1 must be a non-negative integer")],
)  # fmt: skip
def test_bad_guidance_inputs_are_refused(bad: str, message: str) -> None:
    deck = with_overrides(parse_text(hover_deck(100.0, 0, 0, 0, 1.0), "h.inp"), [bad])
    with pytest.raises(MplcliError, match=message):
        fly(deck)


@pytest.mark.parametrize("npc2", [1, 2], ids=["rk4", "dp54"])
def test_a_law_code_runs_cycles_on_its_schedule_until_turned_off(npc2: int) -> None:
    # a law code no law answers: the cycles run (and are counted), nothing is commanded
    events = """
 $gendat
  event = 2, 0.0, critr = 'time', value = 1.05, guidm = 999, guidhz = 4.0,
 $
 $gendat
  event = 3, 0.0, critr = 'time', value = 3.4, guidm = 0,
 $
"""
    text = hover_deck(weight_at(1000.0), 180.0, 0.0, 180.0, 5.0).replace(
        " $gendat\n  event = 2, 0.0, critr = 'time', value = 5.0, endprb = 1,",
        events + " $gendat\n  event = 4, 0.0, critr = 'time', value = 5.0, endprb = 1,",
    )
    result = fly_batch(parse_text(text.replace("npc(2) = 1", f"npc(2) = {npc2}"), "cycles.inp"))
    # t = 1.05 + k / 4 for k = 0..9 (3.30 < 3.4), none after the law is turned off
    assert result.guidance_cycles.tolist() == [10]


# --- the noise generator -------------------------------------------------------------------


def test_navigation_noise_is_standard_normal_and_a_pure_function_of_its_counter() -> None:
    z = np.array([unit_normal(42, k, j) for k in range(4000) for j in range(6)])
    assert abs(z.mean()) < 4.0 / math.sqrt(z.size)
    assert abs(z.std() - 1.0) < 4.0 / math.sqrt(2 * z.size)
    # components and cycles are uncorrelated
    m = z.reshape(4000, 6)
    c = np.corrcoef(m.T)
    assert np.abs(c - np.eye(6)).max() < 4.0 / math.sqrt(4000)
    assert abs(np.corrcoef(m[:-1, 0], m[1:, 0])[0, 1]) < 4.0 / math.sqrt(4000)
    # the same (seed, k, j) gives the same number; another seed others
    assert unit_normal(42, 17, 3) == unit_normal(42, 17, 3)
    assert unit_normal(43, 17, 3) != unit_normal(42, 17, 3)
    u = np.array([unit_uniform(5, k, 0) for k in range(20000)])
    assert 0.0 < u.min() and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.01


# --- the hook with a recording law (numba disabled, in a child process) ---------------------

_RECORDING_LAW = """
import json, sys, warnings
import numpy as np
warnings.simplefilter("ignore", RuntimeWarning)  # uint64 wrap-around of the hash in Python
from mplcli.engine import stepping, fly_batch
from mplcli.deck import parse_text

seen = []

def guide(law, t, nav, o, f, gpar, gm, cmd, cmd_set):
    seen.append([float(t), *[float(v) for v in nav], float(gpar[0])])
    gm[0] += 1.0
    gm[1] = t
    gm[2 : 8] = nav
    if gpar[1] > 0.0:  # command the throttle to gpar(2) from the first cycle on
        cmd[1] = gpar[1]
        cmd_set[1] = 1

stepping.guide = guide
spec = json.loads(sys.argv[1])
result = fly_batch(parse_text(spec["deck"], "law.inp"), threads=spec["threads"], n=spec["n"])
print(json.dumps({"seen": seen, "gm": result.guidance.tolist(),
                  "cycles": result.guidance_cycles.tolist(),
                  "final": result.final.tolist(), "status": result.status_names}))
"""


def run_law(deck: str, threads: int = 1, n: int = 1) -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    spec = json.dumps({"deck": deck, "threads": threads, "n": n})
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(_RECORDING_LAW), spec],
        capture_output=True, text=True, env=env, check=False, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.splitlines()[-1])


def law_deck(first_law: str, t_end: float, thrust: float | None = None) -> str:
    thrust = weight_at(1000.0) if thrust is None else thrust
    events = f"""
 $gendat
  event = 2, 0.0, critr = 'time', value = 0.3, {first_law}
 $
"""
    return hover_deck(thrust, 180.0, 0.0, 180.0, t_end).replace(
        " $gendat\n  event = 2, 0.0, critr = 'time',",
        events + " $gendat\n  event = 3, 0.0, critr = 'time',",
    )


def true_position() -> np.ndarray:
    lat, lon = 10.0 * DEG, 20.0 * DEG
    r = R + 1000.0
    return r * np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon),
                         math.sin(lat)])  # fmt: skip


def ned(lat: float, lon: float) -> np.ndarray:
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])


def test_cycles_land_on_their_times_see_the_biased_state_and_memory_returns() -> None:
    deck = law_deck("guidm = 7, guidhz = 3.0, gpar(1) = 2.5, navb(1) = 10.0, -4.0, 2.0, "
                    "0.5, 0.0, -0.25,", 2.0)  # fmt: skip
    out = run_law(deck)
    seen = np.array(out["seen"])
    times = seen[:, 0]
    expect = 0.3 + np.arange(len(times)) / 3.0
    assert len(times) == 6  # 0.3, 0.633, 0.967, 1.3, 1.633, 1.967 (< 2.0)
    assert np.abs(times - expect).max() < 1e-10
    assert np.all(seen[:, 7] == 2.5)  # gpar reaches the law
    basis = ned(10.0 * DEG, 20.0 * DEG)  # rows: north, east, down (planet-fixed)
    bias_pos = basis.T @ np.array([10.0, -4.0, 2.0])
    bias_vel = basis.T @ np.array([0.5, 0.0, -0.25])
    assert np.abs(seen[:, 1:4] - (true_position() + bias_pos)).max() < 1e-6
    assert np.abs(seen[:, 4:7] - bias_vel).max() < 1e-8
    gm = np.array(out["gm"])[0]
    assert gm[0] == 6 and gm[1] == pytest.approx(times[-1], abs=0) and out["cycles"] == [6]
    assert np.array_equal(gm[2:8], seen[-1, 1:7])


def test_a_commanded_throttle_holds_from_the_cycle_on() -> None:
    # the engine's thrust is twice the weight; the law commands eta = 0.5 at t = 0.3
    deck = law_deck("guidm = 7, guidhz = 2.0, gpar(2) = 0.5,", 3.0,
                    thrust=2.0 * weight_at(1000.0))  # fmt: skip
    out = run_law(deck)
    final = np.array(out["final"])[0]
    from mplcli.engine.layout import O_ETA, O_GDALT, O_THRUST, O_WR

    assert final[O_ETA] == 0.5 and final[O_THRUST] == pytest.approx(weight_at(1000.0))
    # up at g for 0.3 s, then hovering: wr = -g 0.3 from then on
    g = MU / (R + 1000.0) ** 2
    assert final[O_WR] == pytest.approx(-g * 0.3, rel=1e-3)
    assert final[O_GDALT] == pytest.approx(1000.0 + 0.5 * g * 0.09 + g * 0.3 * 2.7, rel=1e-4)


def test_navigation_noise_statistics_and_threads() -> None:
    sig = [3.0, 2.0, 1.0, 0.3, 0.2, 0.1]
    text = ", ".join(repr(s) for s in sig)
    deck = law_deck(f"guidm = 7, guidhz = 40.0, navs(1) = {text}, navsd = 99,", 60.0)
    out = run_law(deck, threads=1, n=2)
    seen = np.array(out["seen"])
    half = len(seen) // 2
    first = seen[:half]
    basis = ned(10.0 * DEG, 20.0 * DEG)
    err = np.hstack([(first[:, 1:4] - true_position()) @ basis.T, first[:, 4:7] @ basis.T])
    n = len(err)
    assert n == 2388  # t = 0.3 + k / 40 < 60
    assert np.all(np.abs(err.mean(0)) < 4.0 * np.array(sig) / math.sqrt(n))
    assert np.all(np.abs(err.std(0) / np.array(sig) - 1.0) < 4.0 / math.sqrt(2 * n))
    # both trajectories (same seed) saw the same numbers, and 2 threads give the same
    assert np.array_equal(seen[:half], seen[half:])
    two = run_law(deck, threads=2, n=2)
    assert two["gm"] == out["gm"]
    assert sorted(map(tuple, two["seen"])) == sorted(map(tuple, out["seen"]))


def test_the_deck_declares_as_many_law_parameters_as_the_laws_take() -> None:
    from mplcli.deck.registry import VARIABLES
    from mplcli.engine import guidance
    from mplcli.engine import layout as L

    assert VARIABLES["gpar"].size == guidance.NPAR == L.NPAR_G
    assert VARIABLES["navb"].size == VARIABLES["navs"].size == 6


@pytest.mark.parametrize("altref", [0.0, 600.0])
def test_the_ranged_down_error_is_a_fraction_of_the_height_above_altref(altref: float) -> None:
    deck = law_deck("guidm = 7, guidhz = 3.0, navr(1) = 0.01, 0.0,", 2.0).replace(
        "gdalt = 1000.0,", f"gdalt = 1000.0, altref = {altref!r},"
    )
    seen = np.array(run_law(deck)["seen"])
    basis = ned(10.0 * DEG, 20.0 * DEG)
    down = 0.01 * (1000.0 - altref)  # 10 m, then 4 m: the bias shrinks with the height
    err = (seen[:, 1:4] - true_position()) @ basis.T
    assert np.abs(err - [0.0, 0.0, down]).max() < 1e-6
    assert np.abs(seen[:, 4:7]).max() < 1e-8  # the velocity is not ranged


def test_the_ranged_down_noise_has_its_sigma_and_its_own_draws() -> None:
    deck = law_deck("guidm = 7, guidhz = 40.0, navr(1) = 0.0, 0.02, navsd = 99,", 60.0)
    seen = np.array(run_law(deck)["seen"])
    basis = ned(10.0 * DEG, 20.0 * DEG)
    err = (seen[:, 1:4] - true_position()) @ basis.T
    n, sigma = len(err), 0.02 * 1000.0
    assert np.abs(err[:, :2]).max() < 1e-6  # only the down position
    assert abs(err[:, 2].mean()) < 4.0 * sigma / math.sqrt(n)
    assert abs(err[:, 2].std() / sigma - 1.0) < 4.0 / math.sqrt(2 * n)
    # its draws are not the down noise's of navs (draw 2 of each cycle)
    navs = law_deck("guidm = 7, guidhz = 40.0, navs(1) = 0.0, 0.0, 20.0, navsd = 99,", 60.0)
    other = (np.array(run_law(navs)["seen"])[:, 1:4] - true_position()) @ basis.T
    assert abs(np.corrcoef(err[:, 2], other[:, 2])[0, 1]) < 4.0 / math.sqrt(n)
