"""The Appendix D cost on hand-built trajectories, the control table, and the MPL template."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mplcli.campaign.config import load_config
from mplcli.deck import Deck, load_deck, parse_text
from mplcli.deck.render import render_text
from mplcli.errors import MplcliError
from mplcli.mission.controls import (
    CONTROLS,
    NAMES,
    control_space,
    render_state_text,
    template_params,
)
from mplcli.mission.cost import CostConfig, evaluate, local_offsets_m

TARGET = {"lonref": 93.8023, "latrefgd": -15.8384, "altref": 2500.0}
STATE = {
    "gdalt": 13247.23925, "azvelr": 102.79617, "gammar": -21.07023,
    "gdlat": -15.812887, "long": 93.666346, "velr": 501.01721,
}  # fmt: skip
DEG_N = 3376780.0 * math.pi / 180  # rough metres per degree, to place hand-built points


def flight(
    end_north_m: float = 0.0,
    end_east_m: float = 0.0,
    end_alt_m: float = 2500.0,
    end_vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
    start_offset_m: float = 8000.0,
    wprop_end: float = 200.0,
    bank: float = 0.0,
    eta: float = 0.6,
    min_alt: float | None = None,
    engine: bool = True,
) -> dict[str, np.ndarray]:
    """A 7-row record: handoff, parafoil, jettison at 3500 m, engine, ..., the end point."""
    north0, east0 = local_offsets_m(np.array([TARGET["latrefgd"]]), np.array([TARGET["lonref"]]),
                                    TARGET)  # fmt: skip
    assert abs(north0[0]) < 1e-9 and abs(east0[0]) < 1e-9
    # place points by inverting the local offsets (exact: they are linear in lat/long)
    lat1 = TARGET["latrefgd"] + 1.0
    n1, _ = local_offsets_m(np.array([lat1]), np.array([TARGET["lonref"]]), TARGET)
    _, e1 = local_offsets_m(np.array([TARGET["latrefgd"]]), np.array([TARGET["lonref"] + 1.0]),
                            TARGET)  # fmt: skip
    per_n, per_e = float(n1[0]), float(e1[0])
    north = np.array([start_offset_m, 3000.0, 500.0, 300.0, 100.0, 20.0, end_north_m])
    east = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, end_east_m])
    gdalt = np.array([13000.0, 8000.0, 3600.0, 3500.0, 3000.0, 2600.0, end_alt_m])
    if min_alt is not None:
        gdalt[5] = min_alt
    thrust = np.array([0, 0, 0, 1500.0, 1500.0, 1500.0, 0.0]) * (1.0 if engine else 0.0)
    return {
        "time": np.array([0.0, 30.0, 150.0, 151.0, 160.0, 175.0, 190.0]),
        "event": np.array([1.0, 30.0, 250.0, 255.0, 260.0, 265.0, 499.0]),
        "gdalt": gdalt,
        "gdlat": TARGET["latrefgd"] + north / per_n,
        "long": TARGET["lonref"] + east / per_e,
        "ur": np.array([0, 40, 40, 30, 10, 2, end_vel[0]], dtype=float),
        "vr": np.array([0, 0, 0, 0, 0, 0, end_vel[1]], dtype=float),
        "wr": np.array([90, 45, 45, 40, 20, 5, end_vel[2]], dtype=float),
        "wprop": np.array([372, 372, 372, 370, 300, 250, wprop_end], dtype=float),
        "thrust": thrust,
        "eta": np.where(thrust > 0, eta, 0.0),
        "bnkang": np.array([0, bank, bank, 0, 0, 0, 0], dtype=float),
    }


CFG = CostConfig()
ENGINE_N = 3e-9 * 300.0**2  # the engine starts 300 m north of the target


def test_perfect_landing_meets_the_goal() -> None:
    out = evaluate(flight(), TARGET, CFG)
    assert out.cost == 0.0 and out.goal == "met"
    assert out.miss_distance_m == pytest.approx(0.0, abs=1e-6)


def test_near_target_is_cost_over_ten_with_near_weights() -> None:
    out = evaluate(flight(end_north_m=5.0, end_vel=(0.0, 0.0, 2.0)), TARGET, CFG)
    # end_north 25 * 10, end_wr 4 * 30, dist 5 * 250 (near), speed 2 * 1000 (near)
    assert out.goal == "near"
    assert out.terms["end_north"] == pytest.approx(25.0, rel=1e-9)
    assert out.cost == pytest.approx((250 + 120 + 1250 + 2000 + ENGINE_N) / 10, rel=1e-9)
    assert out.miss_distance_m == pytest.approx(5.0, rel=1e-6)  # chord vs tangent plane
    assert out.touchdown_speed_mps == pytest.approx(2.0)


def test_one_metre_but_fast_is_not_the_goal() -> None:
    out = evaluate(flight(end_east_m=0.5, end_vel=(0.0, 0.0, 6.0)), TARGET, CFG)
    # speed 6 > 5 m/s: no shortcut; dist 0.5 <= 10 so the near weights apply
    expected = 0.25 * 10 + 36 * 30 + 0.5 * 250 + 6 * 1000 + ENGINE_N
    assert out.goal == "" and out.cost == pytest.approx(expected, rel=1e-9)


def test_far_uses_far_weights() -> None:
    out = evaluate(flight(end_east_m=100.0), TARGET, CFG)
    assert out.terms["end_east"] == pytest.approx(1e4, rel=1e-9)
    assert out.cost == pytest.approx(1e4 * 10 + 100 * 1000 + ENGINE_N, rel=1e-9)


def test_engine_start_terms() -> None:
    traj = flight()
    traj["gdalt"][3] = 3300.0  # engine starts 200 m low, 300 m north of the target
    out = evaluate(traj, TARGET, CFG)
    assert out.terms["engine_alt"] == pytest.approx(200.0**2)
    assert out.terms["engine_north"] == pytest.approx(300.0**2, rel=1e-9)
    assert out.terms["engine_ur"] == pytest.approx(30.0**2)
    assert out.cost == 0.0  # the goal shortcut still wins
    off = evaluate(flight(end_east_m=50.0, engine=False), TARGET, CFG)
    assert off.terms["engine_alt"] == CFG.no_engine_cost
    assert off.cost == pytest.approx(2500 * 10 + 50 * 1000 + 10 * 1e9 + 2 * 3e-9 * 1e9)


def test_ending_above_the_surface_is_amplified() -> None:
    out = evaluate(flight(end_alt_m=2501.0), TARGET, CFG)
    assert out.terms["end_alt"] == pytest.approx(1e12)
    assert out.terms["dist"] == pytest.approx(1e6)
    just = evaluate(flight(end_alt_m=2500.05), TARGET, CFG)  # within the 0.1 m tolerance
    assert just.goal == "met"


def test_below_the_surface_is_a_crash() -> None:
    out = evaluate(flight(end_north_m=20.0, min_alt=2450.0), TARGET, CFG)
    assert out.below_surface
    assert out.cost == pytest.approx((400 * 10 + 20 * 1000 + ENGINE_N) * 1e55, rel=1e-9)


def test_out_of_propellant() -> None:
    out = evaluate(flight(end_north_m=20.0, wprop_end=0.0), TARGET, CFG)
    assert out.out_of_propellant
    assert out.cost == pytest.approx((400 * 10 + 20 * 1000 + ENGINE_N) * 1e15, rel=1e-9)
    # even a perfect end does not count as the goal without propellant
    assert evaluate(flight(wprop_end=0.0), TARGET, CFG).goal == ""


def test_farther_than_at_the_start_is_lost() -> None:
    # the start is 10.5 km above and 5 km north of the target: 11.6 km away
    lost = evaluate(flight(end_north_m=12000.0, start_offset_m=5000.0), TARGET, CFG)
    base = 12000.0**2 * 10 + 12000.0 * 1000
    assert lost.lost and lost.cost == pytest.approx(base * 1e6, rel=1e-6)
    came_closer = evaluate(flight(end_north_m=12000.0, start_offset_m=20000.0), TARGET, CFG)
    assert not came_closer.lost and came_closer.cost == pytest.approx(base, rel=1e-6)
    # within lost_min_m (5 km) the penalty never applies, even when farther than the start
    near = flight(end_north_m=4000.0, start_offset_m=0.0)
    near["gdalt"][0] = 2500.0
    assert not evaluate(near, TARGET, CFG).lost


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [({"bank": 61.0}, "parafoil bank"), ({"bank": -70.0}, "parafoil bank"),
     ({"eta": 1.2}, "throttle"), ({"eta": -0.1}, "throttle")],
)  # fmt: skip
def test_constraints_cost_1e99(kwargs: dict[str, float], reason: str) -> None:
    out = evaluate(flight(**kwargs), TARGET, CFG)
    assert out.cost == 1e99 and reason in out.constraint
    assert evaluate(flight(bank=59.0), TARGET, CFG).cost == 0.0


def test_thrust_phase_bank_limit() -> None:
    traj = flight()
    traj["bnkang"][4] = 185.0
    assert "thrust-phase" in evaluate(traj, TARGET, CFG).constraint


def measured(traj: dict[str, np.ndarray], **changes: float) -> dict[str, float]:
    """The per-step extrema a flight with these records would have (no excursion between
    rows), with ``changes`` applied."""
    foil = (traj["event"] >= 25) & (traj["event"] < 250)
    on = traj["thrust"] > 0
    out = {
        "max_bank_lifting_deg": float(np.max(np.abs(traj["bnkang"][foil]))),
        "max_bank_thrusting_deg": float(np.max(np.abs(traj["bnkang"][on]))),
        "min_eta_thrusting": float(np.min(traj["eta"][on])),
        "max_eta_thrusting": float(np.max(traj["eta"][on])),
        "min_gdalt_m": float(np.min(traj["gdalt"])),
        "min_wprop_n": float(np.min(traj["wprop"])),
    }
    out.update(changes)
    return out


def test_the_per_step_extrema_agree_with_the_records_when_nothing_happens_between() -> None:
    traj = flight(bank=30.0)
    assert evaluate(traj, TARGET, CFG, extrema=measured(traj)) == evaluate(traj, TARGET, CFG)


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"max_bank_lifting_deg": 60.5}, "parafoil bank"),
        ({"max_bank_thrusting_deg": 181.0}, "thrust-phase bank"),
        ({"max_eta_thrusting": 1.02}, "throttle"),
        ({"min_eta_thrusting": -0.01}, "throttle"),
    ],
)
def test_a_limit_broken_between_records_is_caught_from_the_extrema(
    changes: dict[str, float], reason: str
) -> None:
    traj = flight(bank=30.0)  # every recorded row is within the limits
    assert evaluate(traj, TARGET, CFG).constraint == ""
    out = evaluate(traj, TARGET, CFG, extrema=measured(traj, **changes))
    assert out.cost == CFG.constraint_cost and reason in out.constraint


def test_a_dip_below_the_surface_between_records_is_a_crash() -> None:
    traj = flight()
    assert not evaluate(traj, TARGET, CFG).below_surface
    out = evaluate(traj, TARGET, CFG, extrema=measured(traj, min_gdalt_m=2499.5))
    assert out.below_surface and out.goal == "" and out.cost > 0


def test_a_phase_never_flown_breaks_no_limit() -> None:
    traj = flight(engine=False)
    nan = float("nan")
    x = measured(flight(), max_bank_thrusting_deg=nan, min_eta_thrusting=nan,
                 max_eta_thrusting=nan)  # fmt: skip
    assert evaluate(traj, TARGET, CFG, extrema=x).constraint == ""


def test_weights_come_from_the_config() -> None:
    cfg = load_config(overrides={"cost": {"weights": {"end_east": 1.0}, "dist_weight_far": 0}})
    out = evaluate(flight(end_east_m=100.0), TARGET, cfg.cost)
    assert out.cost == pytest.approx(1e4 + ENGINE_N, rel=1e-9)
    with pytest.raises(MplcliError, match="unknown term"):
        load_config(overrides={"cost": {"weights": {"end_esat": 1.0}}})


def test_local_offsets_match_spheroid_chords() -> None:
    # small offsets: the tangent-plane distance equals the chord between spheroid points
    re, rp = 3393940.0, 3376780.0

    def ecef(lat: float, lon: float, h: float = 2500.0) -> np.ndarray:
        e2 = 1 - rp**2 / re**2
        la, lo = math.radians(lat), math.radians(lon)
        n = re / math.sqrt(1 - e2 * math.sin(la) ** 2)
        return np.array([(n + h) * math.cos(la) * math.cos(lo),
                         (n + h) * math.cos(la) * math.sin(lo),
                         (n * (1 - e2) + h) * math.sin(la)])  # fmt: skip

    lat, lon = TARGET["latrefgd"] + 0.002, TARGET["lonref"] - 0.003
    north, east = local_offsets_m(np.array([lat]), np.array([lon]), TARGET)
    chord = np.linalg.norm(ecef(lat, lon) - ecef(TARGET["latrefgd"], TARGET["lonref"]))
    assert math.hypot(north[0], east[0]) == pytest.approx(chord, rel=1e-5)


def _deck_controls(deck: Deck) -> dict[str, float]:
    """The 25 controls as the hand-written deck sets them (read where the table says)."""
    out = {}
    for c in CONTROLS:
        ev = deck.event(c.event)
        value = ev.value if c.variable == "value" else ev.inputs[c.deck_name][c.deck_index]
        out[c.name] = float(value)  # type: ignore[arg-type]
    return out


def test_template_renders_the_hand_written_mpl_deck(decks_dir) -> None:  # type: ignore[no-untyped-def]
    # decks/mpl.inp with its includes mpl_init.dat, mpl_firewire.dat, mpl_bank.dat and
    # mpl_thrust.dat: the template with the same state and controls gives the same deck
    hand = load_deck(decks_dir / "mpl.inp")
    state = {k: float(hand.events[0].inputs[k]) for k in STATE}  # type: ignore[arg-type]
    text = render_text("mpl", template_params(state, _deck_controls(hand)))
    assert parse_text(text, "rendered.inp").same_content(hand)


def test_every_control_lands_where_the_table_says() -> None:
    rng = np.random.default_rng(3)
    lower, upper = control_space().arrays()
    x = lower + rng.random(len(NAMES)) * (upper - lower)
    deck = parse_text(render_state_text(STATE, x), "x.inp")
    for value, c in zip(x, CONTROLS, strict=True):
        event = deck.event(c.event)
        got = event.value if c.variable == "value" else event.inputs[c.deck_name][c.deck_index]
        assert got == value, c.name  # exact: the template prints repr floats


def test_control_table_order_and_bounds() -> None:
    assert NAMES[:7] == ("t1", "t2", "t3", "t4", "t5", "t6", "t7")
    assert NAMES[-3:] == ("thr1", "thr2", "thr3") and len(NAMES) == 25
    assert all(c.lower < c.upper and c.argument for c in CONTROLS)
    space = control_space({"t1": [5, 50]})
    assert space.bound("t1") == (5.0, 50.0)
    with pytest.raises(MplcliError, match="unknown control"):
        control_space({"t9": [0, 1]})
    with pytest.raises(MplcliError, match="lower < upper"):
        control_space({"t1": [5, 5]})


def test_engine_stops_count_as_crash_or_failure() -> None:
    # the engine stops a run at the surface when the touchdown event was not armed yet
    crash = evaluate(flight(end_north_m=20.0), TARGET, CFG, status="impact")
    assert crash.below_surface and crash.cost == pytest.approx(
        (400 * 10 + 20 * 1000 + ENGINE_N) * 1e55, rel=1e-9
    )
    assert evaluate(flight(), TARGET, CFG, status="impact").goal == ""
    failed = evaluate(flight(), TARGET, CFG, status="nan")
    assert failed.cost == 1e99 and "nan" in failed.constraint


def test_both_boxes_are_selectable_and_the_configs_match_them() -> None:
    from mplcli.mission.controls import HARDWARE_BOUNDS, PARAFOIL_BANK_LIMIT_DEG

    physics, hardware = control_space(), control_space(box="hardware")
    assert physics.bound("aoa1") == (-180.0, 0.0) and physics.bound("ss1") == (-90.0, 90.0)
    assert physics.bound("b1") == (-90.0, 90.0) and physics.bound("t1")[0] == 0.0
    assert hardware.bound("b1") == (-60.0, 60.0) and hardware.bound("t1")[0] == 16.0
    for name, pair in HARDWARE_BOUNDS.items():  # the hardware box only narrows
        lo, hi = physics.bound(name)
        assert lo <= pair[0] < pair[1] <= hi, name
    with pytest.raises(MplcliError, match="unknown box"):
        control_space(box="wide")
    assert load_config().space == physics
    assert load_config("hardware").space == hardware
    # the cost's parafoil-bank constraint matches each box's bank bound
    assert load_config().cost.parafoil_bank_limit_deg == PARAFOIL_BANK_LIMIT_DEG["physics"]
    assert load_config("hardware").cost.parafoil_bank_limit_deg == PARAFOIL_BANK_LIMIT_DEG[
        "hardware"
    ] == hardware.bound("b1")[1]  # fmt: skip


def test_the_seed_metric_on_a_known_pair_of_points() -> None:
    from mplcli.campaign.summary import SEED_RMARS_M, seed_metric_distance_m
    from mplcli.mission.cost import miss_distance_m

    assert SEED_RMARS_M == 5_082_330.0  # 3393940 + 3376780/2, MATLAB precedence
    lat, lon = TARGET["latrefgd"] + 0.001, TARGET["lonref"] + 0.001
    seed = float(seed_metric_distance_m(lat, lon, 2500.0, TARGET))
    per_deg = math.pi / 180 * 5_082_330.0
    assert seed == pytest.approx(math.hypot(0.001 * per_deg, 0.001 * per_deg), rel=1e-9)
    assert seed == pytest.approx(125.446, abs=1e-3)
    ours = miss_distance_m(lat, lon, 2500.0, TARGET)
    # north 1.50x (rmars / the local meridian radius), east 1.56x (no cos(lat))
    assert 1.50 < seed / ours < 1.56
    # more than 0.1 m above the target altitude: the altitude counts 1e6 times (cost_endalt)
    assert float(seed_metric_distance_m(TARGET["latrefgd"], TARGET["lonref"], 2500.2,
                                        TARGET)) == pytest.approx(2e5)  # fmt: skip


def test_the_flight_integrator_reaches_the_program_and_the_written_deck() -> None:
    from mplcli.campaign.problem import state_program
    from mplcli.engine import layout as L

    default, dp = load_config(), load_config(overrides={"flight": {"integrator": 4}})
    s_rk4 = state_program(STATE, default).arrays["s0"]
    s_dp = state_program(STATE, dp).arrays["s0"]
    assert (s_rk4[L.S_NPC2], s_dp[L.S_NPC2]) == (1.0, 2.0)  # RK4, Dormand-Prince
    assert s_dp[L.S_RTOL] == L.INTEGRATORS[4][1]
    x = 0.5 * np.add(*control_space().arrays())
    deck = parse_text(render_state_text(STATE, x, integrator=4), "x.inp")
    assert deck.events[0].inputs["npc"][2] == 4
    # the default leaves the deck and the campaign digest as they were without the option
    assert render_state_text(STATE, x) == render_state_text(STATE, x, integrator=1)
    assert "flight" not in default.to_dict() and dp.to_dict()["flight"] == {"integrator": 4}
    assert dp.digest() != default.digest()


@pytest.mark.parametrize("bad", [0, 6, 1.5, True, "4"])
def test_an_unknown_integrator_is_refused_naming_the_section(bad: object) -> None:
    with pytest.raises(MplcliError, match=r"\[flight\] integrator must be one of 1, 2, 3, 4, 5"):
        load_config(overrides={"flight": {"integrator": bad}})
    with pytest.raises(MplcliError, match="unknown key"):
        load_config(overrides={"flight": {"integrater": 4}})


def test_the_adaptive_configuration_changes_only_the_integrator() -> None:
    default, adaptive = load_config().to_dict(), load_config("adaptive").to_dict()
    assert adaptive.pop("flight") == {"integrator": 4}
    assert adaptive == default


def test_the_report_says_which_limits_bind() -> None:
    import pandas as pd

    from mplcli.campaign.summary import limits

    results = pd.DataFrame({
        "max_parafoil_bank_deg": [89.5, 40.0, float("nan")],
        "min_throttle_on": [0.2, 0.005, 0.3],
        "max_q_pa": [590.0, 600.0, 595.0],
    })  # fmt: skip
    rows = {r["column"]: r for r in limits(results, {"parafoil_bank_limit_deg": 90.0,
                                                     "eta_min": 0.0})}  # fmt: skip
    assert rows["max_parafoil_bank_deg"] == {"column": "max_parafoil_bank_deg", "unit": "deg",
                                             "states": 2, "worst": 89.5, "limit": 90.0,
                                             "at_limit": 1}  # fmt: skip
    assert rows["min_throttle_on"]["worst"] == 0.005 and rows["min_throttle_on"]["at_limit"] == 1
    assert rows["max_q_pa"]["worst"] == 600.0 and "limit" not in rows["max_q_pa"]
    assert "max_thrust_tilt_deg" not in rows  # a run written before the columns existed


def test_a_graded_barrier_ranks_broken_limits_by_how_far() -> None:
    graded = replace(CFG, constraint_excess_weight=1.0)
    a = evaluate(flight(bank=61.0), TARGET, graded)
    b = evaluate(flight(bank=-75.0), TARGET, graded)
    assert a.cost == pytest.approx(1e99 * (1 + 1 / 60), rel=1e-12)
    assert b.cost == pytest.approx(1e99 * (1 + 15 / 60), rel=1e-12) and b.cost > a.cost
    eta = evaluate(flight(eta=1.2), TARGET, graded)  # 0.2 beyond a range of 1
    assert eta.cost == pytest.approx(1e99 * 1.2, rel=1e-12) and "throttle" in eta.constraint
    failed = evaluate(flight(), TARGET, graded, status="nan")
    assert failed.cost > b.cost and "nan" in failed.constraint
    traj = flight(bank=30.0)  # the extrema grade it too
    between = evaluate(traj, TARGET, graded, extrema=measured(traj, max_bank_lifting_deg=66.0))
    assert between.cost == pytest.approx(1e99 * 1.1, rel=1e-12)
    # the flat barrier (weight 0, the seed's) costs the same for every broken limit
    assert evaluate(flight(bank=75.0), TARGET, CFG).cost == evaluate(flight(bank=61.0), TARGET,
                                                                      CFG).cost == 1e99  # fmt: skip
