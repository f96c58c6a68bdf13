"""Events as POST runs them: arming, skipping, tdurp, stops, steering carry-over, errors."""

from __future__ import annotations

import math

import pytest

from mplcli.deck import parse_text
from mplcli.engine import compile_deck, fly
from mplcli.errors import MplcliError

R = 3389500.0


def deck(first: str, *events: str, tables: str = "") -> str:
    head = f"""
 $search
 $
 $gendat
  event = 1, 0.0,
  npc(3) = 4, npc(4) = 2, npc(16) = 1, npc(5) = 0,
  re = {R}, rp = {R}, mu = 0.0, omega = 0.0, go = 3.71,
  wgtsg = 3710.0, altmin = -1.0e7, maxtim = 1.0e6, gdlat = 0.0, long = 0.0,
  gdalt = 10000.0, velr = 10.0, gammar = -90.0, dt = 0.1, pinc = 1.0,
{first}
 $
{tables}
"""
    return head + "\n".join(f" $gendat\n{e}\n $" for e in events)


def flown(text: str, **overrides: float):  # type: ignore[no-untyped-def]
    return fly(compile_deck(parse_text(text, "t.inp")), overrides or None)


def test_secondary_events_fire_as_a_chain_with_tdurp_from_the_last_event() -> None:
    tr = flown(deck(
        "",
        "event = 10, 0.0, critr = 'tdurp', value = 2.0,",
        "event = 11, 1.0, critr = 'tdurp', value = 3.0,",
        "event = 12, 1.0, critr = 'tdurp', value = 4.0,",
        "event = 20, 0.0, critr = 'time', value = 100.0, endprb = 1,",
    ))  # fmt: skip
    times = {e.number: e.time for e in tr.events}
    assert tr.status == "ok"
    assert times[10] == pytest.approx(2.0, abs=1e-12)
    assert times[11] == pytest.approx(5.0, abs=1e-12)
    assert times[12] == pytest.approx(9.0, abs=1e-12)
    assert tr.final["time"] == pytest.approx(100.0)


def test_a_secondary_still_unmet_when_the_next_primary_fires_is_skipped() -> None:
    tr = flown(deck(
        "",
        "event = 10, 0.0, critr = 'tdurp', value = 1.0,",
        "event = 11, 1.0, critr = 'tdurp', value = 50.0,",
        "event = 12, 1.0, critr = 'tdurp', value = 1.0,",
        "event = 20, 0.0, critr = 'gdalt', value = 9900.0,",
        "event = 30, 0.0, critr = 'tdurp', value = 0.0, endprb = 1,",
    ))  # fmt: skip
    status = {e.number: e.status for e in tr.events}
    assert status == {1: "fired", 10: "fired", 11: "skipped", 12: "skipped", 20: "fired",
                      30: "fired"}  # fmt: skip
    # 20 fires on the crossing 10 s in; 30 (tdurp = 0) fires at the same instant
    assert tr.event(20).time == pytest.approx(10.0, abs=1e-6)
    assert tr.event(30).time == tr.event(20).time


def test_secondary_armed_alongside_a_crossing_primary_fires_first_when_it_comes_first() -> None:
    tr = flown(deck(
        "",
        "event = 10, 0.0, critr = 'tdurp', value = 1.0,",
        "event = 11, 1.0, critr = 'tdurp', value = 2.0,",
        "event = 20, 0.0, critr = 'gdalt', value = 9900.0, endprb = 1,",
    ))  # fmt: skip
    assert [e.status for e in tr.events] == ["fired"] * 4
    assert tr.event(11).time == pytest.approx(3.0, abs=1e-12)


def test_time_criterion_already_passed_fires_at_once_and_other_criteria_land_on_the_value() -> None:
    tr = flown(deck(
        "",
        "event = 10, 0.0, critr = 'tdurp', value = 5.0,",
        "event = 11, 0.0, critr = 'time', value = 2.0,",
        "event = 12, 0.0, critr = 'velr', value = 10.0,",
        "event = 13, 0.0, critr = 'gdalt', value = 9876.54321, endprb = 1,",
    ))  # fmt: skip
    assert tr.event(11).time == pytest.approx(5.0)  # armed at 5 s, its time 2 s had passed
    assert tr.event(12).time == pytest.approx(5.0)  # velr is already 10 (within tolerance)
    state = tr.state_at(13)
    assert state is not None and abs(state["gdalt"] - 9876.54321) < 1e-6
    assert tr.event(13).time == pytest.approx((10000.0 - 9876.54321) / 10.0, abs=1e-6)


def test_stops_report_their_reason() -> None:
    impact = flown(deck("altref = 9990.0,", "event = 2, 0.0, critr = 'time', value = 60.0,"))
    assert impact.status == "impact"
    assert impact.final["gdalt"] == pytest.approx(9990.0, abs=1e-6)
    assert "before the final event" in impact.reason
    assert impact.event(2).status == "not reached"
    low = flown(deck("altmin = 9995.0, altref = -1.0e6,",
                     "event = 2, 0.0, critr = 'time', value = 60.0,"))  # fmt: skip
    assert low.status == "altmin" and low.final["time"] == pytest.approx(0.5, abs=1e-6)
    high = flown(deck("gammar = 90.0, altmax = 10002.5,",
                      "event = 2, 0.0, critr = 'time', value = 60.0,"))  # fmt: skip
    assert high.status == "altmax" and high.final["gdalt"] == pytest.approx(10002.5, abs=1e-6)
    slow = flown(deck("maxtim = 7.25,", "event = 2, 0.0, critr = 'time', value = 60.0,"))
    assert slow.status == "maxtim" and slow.final["time"] == pytest.approx(7.25, abs=1e-12)
    broken = flown(deck("", "event = 2, 0.0, critr = 'time', value = 1.0, wjett = 3710.0,",
                        "event = 3, 0.0, critr = 'time', value = 60.0,"))  # fmt: skip
    assert broken.status == "nan"


def test_engine_cut_when_the_propellant_runs_out() -> None:
    tables = """
 $tab
  table = 'tvc1t', 0, 3000.0,
 $"""
    tr = flown(deck("wpropi = 100.0, iengmf(1) = 1, iwpf(1) = 1, ispv(1) = 300.0,",
                    "event = 2, 0.0, critr = 'time', value = 20.0, endprb = 1,",
                    tables=tables))  # fmt: skip
    assert tr.cutoff_time == pytest.approx(100.0 / (3000.0 / 300.0), abs=1e-6)
    assert tr.final["wprop"] == 0.0 and tr.final["thrust"] == 0.0
    assert tr.propellant_used_n == pytest.approx(100.0)


def test_steering_polynomials_carry_over_unless_re_set() -> None:
    tr = flown(deck(
        "bnkpc(1) = 10.0, bnkpc(2) = 1.0, alppc(1) = 2.0,",
        "event = 10, 0.0, critr = 'tdurp', value = 5.0, iguid(8) = 0,",
        "event = 11, 0.0, critr = 'tdurp', value = 3.0, alppc(1) = 7.0,",
        "event = 12, 0.0, critr = 'tdurp', value = 2.0, iguid(8) = 1,",
        "event = 13, 0.0, critr = 'tdurp', value = 4.0, bnkpc(1) = 0.0, iguid(8) = 0,",
        "event = 14, 0.0, critr = 'tdurp', value = 1.0, endprb = 1,",
    ))  # fmt: skip
    at = {e.number: tr.state_at(e.number) for e in tr.events}
    assert at[10]["bnkang"] == pytest.approx(15.0)  # carried: 10 + 1 * 5
    assert at[11]["bnkang"] == pytest.approx(18.0)  # still the event-1 law
    assert at[11]["alpha"] == pytest.approx(7.0)  # a coefficient alone re-sets its channel
    assert at[12]["bnkang"] == pytest.approx(10.0)  # re-set: restarts from bnkpc(1)
    assert at[13]["bnkang"] == pytest.approx(14.0)  # flag 0 wins over the new coefficient
    assert at[14]["bnkang"] == pytest.approx(15.0)


def test_compile_errors_name_the_problem() -> None:
    with pytest.raises(MplcliError, match="criterion 'foo'"):
        compile_deck(parse_text(deck("", "event = 2, 0.0, critr = 'foo', value = 1.0,"), "t.inp"))
    with pytest.raises(MplcliError, match="can only be set at the first event"):
        compile_deck(parse_text(deck("", "event = 2, 0.0, critr = 'time', value = 1.0, "
                                     "mu = 1.0,"), "t.inp"))  # fmt: skip
    with pytest.raises(MplcliError, match="npc\\(2\\) = 6"):
        compile_deck(parse_text(deck("npc(2) = 6,", "event = 2, 0.0, critr = 'time', "
                                     "value = 1.0,"), "t.inp"))  # fmt: skip
    with pytest.raises(MplcliError, match="needs the tables atemt, prest"):
        compile_deck(parse_text(deck("npc(5) = 6,", "event = 2, 0.0, critr = 'time', "
                                     "value = 1.0,"), "t.inp"))  # fmt: skip
    program = compile_deck(parse_text(deck("", "event = 2, 0.0, critr = 'time', "
                                           "value = 1.0,"), "t.inp"))  # fmt: skip
    with pytest.raises(MplcliError, match="bnkpc\\(1\\)@2 is not a numeric input"):
        fly(program, {"bnkpc(1)@2": 3.0})
    with pytest.raises(MplcliError, match="dt@1 must be positive"):
        fly(program, {"dt": 0.0})


def test_named_atmospheres() -> None:
    for model, rho in (("glenn", 0.699 * math.exp(-0.9) / (0.1921 * (273.1 - 45.6))),
                       ("exponential", 0.016 * math.exp(-10000.0 / 11300.0))):  # fmt: skip
        tr = flown(deck(f"atmos = '{model}',", "event = 2, 0.0, critr = 'tdurp', value = 0.0,"))
        assert tr.columns["rho"][0] == pytest.approx(rho, rel=1e-12)
