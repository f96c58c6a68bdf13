"""Closed-loop guidance flown through the engine: the powered law on analytic cases (a
vertical descent from rest, a lateral offset), its limits read back from the records,
the parafoil law's jettison states, and the closed-loop MPL deck on the bundled handoff
states with no dispersion and no navigation error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mplcli.deck import load_deck, parse_text
from mplcli.engine import compile_deck, fly, fly_batch
from mplcli.engine import guidance as G
from mplcli.errors import MplcliError
from mplcli.mission.dispersed import disperse, fly_cases
from mplcli.mission.guided import POWERED_PARAMS, guided_deck
from mplcli.pipeline.columns import SPHERICAL

ROOT = Path(__file__).resolve().parents[2]
MPL = ROOT / "mplcli" / "data" / "decks" / "mpl.inp"
STATES = ROOT / "mplcli" / "data" / "handoff_states.parquet"
ALTREF = 2500.0


def _gpar_text(**values: float) -> str:
    items = sorted((p.index, values.get(name, p.default)) for name, p in POWERED_PARAMS.items())
    return "\n".join(f"  gpar({i}) = {v!r}," for i, v in items)


def powered_deck(height: float, north: float = 0.0, velr: float = 0.0, **params: float) -> str:
    """A lander ``height`` above the target (the MPL lander after the jettison: 1660.6 N,
    372 N of propellant, 2800 N engine), ``north`` metres north of it, at rest or moving
    at ``velr`` m/s straight down, the powered law from the start at 10 Hz."""
    lat = -15.8384 + north / 3376780.0 * 57.29577951308232
    return f"""l$search
  srchm = 0,
 $
l$gendat
  event = 1, 0.0,
  fesn = 500,
  npc(2) = 1,
  dt = 0.1,
  npc(3) = 4,
  npc(4) = 2,
  npc(40) = 3,
  gdalt = {ALTREF + height!r}, gdlat = {lat!r}, long = 93.8023,
  velr = {max(velr, 1e-3)!r}, azvelr = 0.0, gammar = -90.0,
  npc(12) = 2,
  lonref = 93.8023, latrefgd = -15.8384, altref = {ALTREF!r},
  npc(8) = 3,
  sref = 4.5238934,
  npc(5) = 6,
  npc(16) = 0,
  re = 3393940.0, rp = 3376780.0, mu = 4.28282868534e+13, omega = 7.088218e-05,
  go = 3.718,
  maxtim = 600.0, altmax = 550000., altmin = -3000.0,
  wgtsg = 1660.6, wpropi = 372.0,
  npc(9) = 1, npc(27) = 1, npc(22) = 2, neng = 1,
  ispv(1) = 553.9, 553.9,
  iwdf(1) = 2,
  iengmf(1) = 1,
  iwpf(1) = 1,
  iengt(1) = 0,
  iguid(1) = 2,
  etapc(1) = 0.5,
  guidm = {G.LAW_POWERED},
  guidhz = 10.0,
{_gpar_text(**params)}
 $
l$stab
  table = 'prest', 1, 'gdalt', 2, 1, 1, 1, 1859, 6.36383, 4217, 6.15610,
 $
l$stab
  table = 'atemt', 1, 'gdalt', 2, 1, 1, 1, 1859, 223.766, 4217, 220.502,
 $
l$stab
  table = 'tvc1t', 0, 2800.0,
 $
l$stab
  table = 'ae1t', 0, 0.2,
 $
l$tab
  table = 'pi1t', 0, -90.0,
 $
l$tab
  table = 'yi1t', 0, 0.0,
 $
l$tab
  table = 'cdt', 0, 2.0,
 $
l$tab
  table = 'clt', 0, 0.0,
  endphs = 1,
 $
l$gendat
  event = 499, 0.0,
  critr = 'gdalt',
  value = {ALTREF!r},
  iengmf(1) = 0,
  iwpf(1) = 0,
  guidm = 0,
  endphs = 1,
 $
l$gendat
  event = 500, 0.0,
  critr = 'tdurp',
  value = 0,
  endphs = 1,
  endjob = 1,
  endprb = 1,
 $
"""


def _landing(text: str):
    t = fly(parse_text(text, "powered.inp"))
    assert t.status == "ok", t.reason
    return t


def test_vertical_descent_from_rest_lands_softly_below():
    t = _landing(powered_deck(1000.0))
    off = t.target_offset()
    assert t.touchdown_speed_mps <= 1.0
    assert off["horizontal"] < 0.5
    assert t.propellant_used_n < 372.0


def test_lateral_offset_of_200_m_is_nulled():
    t = _landing(powered_deck(1000.0, north=200.0))
    assert t.target_offset()["horizontal"] < 0.5
    assert t.touchdown_speed_mps <= 1.0


def test_a_large_offset_at_the_final_height_is_flown_on_the_propellant_left():
    """At the final height 150 m from the target with 120 N of propellant: crawling at the
    offset used to hold the descent up until the tanks ran dry (a fall); the law crosses
    only what the propellant left pays for and touches down softly before it runs out."""
    text = powered_deck(22.0, north=150.0).replace("wpropi = 372.0", "wpropi = 120.0")
    t = _landing(text)
    assert t.propellant_used_n < 120.0
    assert t.touchdown_speed_mps <= 1.0


def test_thrust_stays_within_its_limits():
    """Read back from the records: the throttle within [eta_min, 1] while the engine
    burns, the thrust's tilt (from the flown attitude) within the tilt limit."""
    tilt_max, eta_min = 20.0, 0.15
    t = _landing(powered_deck(1000.0, north=300.0, velr=40.0, tilt_max_deg=tilt_max,
                              eta_min=eta_min))  # fmt: skip
    cols = t.columns
    burning = cols["thrust"] > 0.0
    assert burning.sum() > 10
    eta = cols["eta"][burning]
    assert eta.min() >= eta_min - 1e-9 and eta.max() <= 1.0 + 1e-9
    assert t.target_offset()["horizontal"] < 1.0 and t.touchdown_speed_mps <= 1.0
    # the horizontal acceleration the engine gave is bounded by the tilt: at most full
    # thrust over the lightest mass times sin(tilt), plus a drag allowance (the descent
    # is nearly vertical, so the drag is too)
    df = t.to_pandas().drop_duplicates("time")
    df = df[df["thrust"] > 0.0]
    dv = np.gradient(df[["ur", "vr"]].to_numpy(), df["time"].to_numpy(), axis=0)
    bound = 2800.0 / ((1660.6 - 372.0) / 3.718) * np.sin(np.radians(tilt_max)) + 0.3
    assert np.hypot(dv[:, 0], dv[:, 1]).max() < bound


@pytest.fixture(scope="module")
def states() -> pd.DataFrame:
    return pd.read_parquet(STATES).iloc[:12]


@pytest.fixture(scope="module")
def guided_batch(states):
    program = compile_deck(guided_deck(load_deck(MPL), "replan", 10.0))
    first = program.events[0].number
    params = {(first, k, None): states[k].to_numpy(float) for k in SPHERICAL}
    return fly_batch(program, params, record=False)


def test_closed_loop_lands_on_target_without_dispersion(guided_batch):
    """No dispersion, no navigation error: every bundled handoff state lands on the
    target (within 1 m) at <= 1 m/s, with the propellant carried."""
    off = guided_batch.target_offsets()
    assert guided_batch.status_names == ["ok"] * len(guided_batch)
    assert np.all(off["horizontal"] < 1.0)
    assert np.all(guided_batch.column("velr") <= 1.0)
    assert np.all(guided_batch.column("wprop") > 0.0)


def test_parafoil_brings_handoff_states_to_the_jettison_near_the_target(guided_batch):
    """The parafoil law's range to the target at the jettison (its memory at the last
    cycle) is within 2 km for every state, and its median within the 600 m aim range."""
    rng = guided_batch.guidance[:, G.G_PF_RANGE]
    assert np.all(rng < 2000.0)
    assert np.median(rng) < 600.0


def test_guided_flight_is_deterministic(states):
    program = compile_deck(guided_deck(load_deck(MPL), "replan", 10.0))
    first = program.events[0].number
    params = {(first, k, None): states[k].to_numpy(float)[:3] for k in SPHERICAL}
    a = fly_batch(program, params, record=False, threads=1)
    b = fly_batch(program, params, record=False, threads=2)
    assert np.array_equal(a.final, b.final) and np.array_equal(a.guidance, b.guidance)


def test_dispersed_case_deck_takes_the_closed_loop():
    """A dispersed deck built on the closed-loop deck flies; the open-loop bank events
    are neutralized and the thrust events gone in it too."""
    dd = disperse(guided_deck(load_deck(MPL), "replan", 10.0))
    case = dd.case_deck(3)
    assert not {255.0, 260.0, 265.0} & {e.number for e in case.events}
    out = fly_cases(dd, [3], record=False)
    assert out.status_names == ["ok"]
    assert out.guidance[0, G.G_PW_N] > 0


def test_a_deck_without_the_mpl_events_is_refused():
    text = powered_deck(500.0)
    with pytest.raises(MplcliError, match="MPL event structure"):
        guided_deck(parse_text(text, "powered.inp"), "replan", 10.0)


def test_an_early_fire_wire_fires_at_full_inflation_and_still_lands(states):
    """``firewire_s = 0`` fires the wire at the instant the chute is fully open (event 22),
    where the deck's own time is later; the parafoil law spends the extra height and the
    closed loop still lands on the target."""
    deck = load_deck(MPL)
    first = compile_deck(deck).events[0].number
    params = {(first, k, None): states[k].to_numpy(float)[:4] for k in SPHERICAL}
    own = fly_batch(compile_deck(guided_deck(deck, "replan", 10.0)), params, record=False)
    early = fly_batch(compile_deck(guided_deck(deck, "replan", 10.0, firewire_s=0.0)), params,
                      record=False)  # fmt: skip
    assert np.all(own.event_times(25.0) - own.event_times(22.0) > 1.0)
    assert np.allclose(early.event_times(25.0), early.event_times(22.0), rtol=0.0, atol=1e-9)
    assert early.status_names == ["ok"] * 4
    assert np.all(early.target_offsets()["horizontal"] < 1.0)
    assert np.all(early.column("velr") <= 1.0)


@pytest.mark.parametrize(
    ("guidance", "firewire", "expected"),
    [("powered", 0.0, "for the parafoil law"), ("replan", -1.0, "expected a time >= 0 s"),
     ("replan", float("nan"), "expected a time >= 0 s")],
)  # fmt: skip
def test_a_fire_wire_time_the_deck_cannot_fly_is_refused(guidance, firewire, expected):
    with pytest.raises(MplcliError, match=expected):
        guided_deck(load_deck(MPL), guidance, 10.0, firewire_s=firewire)
