"""The scenario decks render and check with their search blocks; the first-guess heuristic
points the thrust at the target on hand-built geometries; the sample is uniform and seeded."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from mplcli.campaign.scenarios import ellipse_km, sample_states
from mplcli.deck.render import render_text
from mplcli.errors import MplcliError
from mplcli.mission import scenarios
from mplcli.mission.scenarios import (
    CARRY_M,
    GO,
    HOVER_TILT_DEG,
    SCENARIOS,
    Geometry,
    first_guess,
    geometry,
    hover_guess,
    render_scenario,
    scenario_params,
)
from mplcli.targeting import (
    CONVERGED,
    Condition,
    Cost,
    Independent,
    Iteration,
    SearchResult,
    SearchSpec,
    search_spec,
)

NOMINAL = {
    "gdalt": 13247.23925,
    "azvelr": 102.79617,
    "gammar": -21.07023,
    "gdlat": -15.812887,
    "long": 93.666346,
    "velr": 501.01721,
}
HOVER = {
    "gdalt": 3000.0,
    "azvelr": 72.6,
    "gammar": -75.0,
    "gdlat": -15.8397,
    "long": 93.7976,
    "velr": 1.38,
    "wgtsg": 1560.0,
    "wpropi": 250.0,
}

# (template, independents, conditions, cost event or None)
DECKS = [
    ("scen_baseline", NOMINAL, 6, 8, None),
    ("scen_chute_thrust", NOMINAL, 15, 8, 7.0),
    ("scen_hover1", NOMINAL, 6, 5, 6.0),
    ("scen_hover2", HOVER, 10, 10, None),
    ("scen_oneturn", NOMINAL, 9, 8, 499.0),
]


@pytest.mark.parametrize(
    ("template", "params", "n_ind", "n_dep", "cost_event"), DECKS, ids=[d[0] for d in DECKS]
)
def test_each_scenario_deck_renders_checks_and_holds_its_search(
    template: str, params: dict, n_ind: int, n_dep: int, cost_event: float | None
) -> None:
    deck = render_scenario(template, params)  # parse_text: a deck error would raise
    spec = search_spec(deck)
    assert spec is not None and spec.method == 4
    assert len(spec.independents) == n_ind and len(spec.conditions) == n_dep
    if cost_event is None:
        assert spec.cost is None
    else:
        assert spec.cost is not None and spec.cost.name == "dprng1"
        assert spec.cost.event == cost_event and spec.cost.sense == -1


def test_the_baseline_targets_the_seeds_touchdown_bands() -> None:
    spec = search_spec(render_scenario("scen_baseline", NOMINAL))
    assert spec is not None
    bands = {(c.name, c.kind): c.target for c in spec.conditions}
    assert bands[("ur", 1)] == 0.1 and bands[("ur", -1)] == 2.1
    assert bands[("vr", 1)] == 0.1 and bands[("vr", -1)] == 2.1
    assert bands[("wr", 0)] == 2.0
    assert bands[("gdalt", 1)] == 2499.0 and bands[("gdalt", -1)] == 2500.0
    assert {u.key[0] for u in spec.independents} == {4.0, 5.0}  # the 1000 m and 500 m events


def test_the_hover_is_the_speed_null_targeted_500_m_above_the_surface() -> None:
    deck = render_scenario("scen_hover1", NOMINAL)
    hover = deck.events[-1]
    assert hover.criterion == "velr" and hover.value == 1.0  # the gravity turn's speed null
    spec = search_spec(deck)
    assert spec is not None
    altitude = next(c for c in spec.conditions if c.name == "gdalt")
    assert altitude.event == hover.number and altitude.kind == 0
    assert altitude.target == 2500.0 + 500.0  # the seed's hover, above the 2500 m surface
    assert {(c.name, c.kind) for c in spec.conditions} >= {("ur", 0), ("vr", 0), ("wr", 0)}


def test_the_thrust_on_the_parachute_has_the_seeds_15_controls_at_three_events() -> None:
    spec = search_spec(render_scenario("scen_chute_thrust", NOMINAL))
    assert spec is not None
    keys = [(u.key[0], u.key[1], u.key[2]) for u in spec.independents]
    per_event = [(n, i) for _, n, i in keys[:5]]
    assert per_event == [("etapc", 1), ("alppc", 1), ("alppc", 2), ("betpc", 1), ("betpc", 2)]
    assert [k[0] for k in keys] == [4.0] * 5 + [5.0] * 5 + [6.0] * 5


def test_a_missing_state_parameter_is_a_clear_error() -> None:
    with pytest.raises(MplcliError, match="gdalt"):
        render_text("scen_baseline", {k: v for k, v in NOMINAL.items() if k != "gdalt"})
    with pytest.raises(MplcliError, match="unknown scenario"):
        scenario_params("nope", NOMINAL)


def test_geometry_of_a_target_straight_ahead_and_to_the_right() -> None:
    # heading due east from the target's latitude: the target 10 km east lies ahead
    lon0 = 93.8023 - 10_000.0 / (math.radians(1.0) * 3_396_440.0 * math.cos(math.radians(15.8384)))
    geo = geometry({"gdlat": -15.8384, "long": lon0, "azvelr": 90.0})
    assert geo.along_m == pytest.approx(10_000.0 - CARRY_M, abs=150.0)
    assert abs(geo.cross_m) < 50.0
    assert geo.bearing_deg == pytest.approx(90.0, abs=0.5)
    # heading due north, same point: the target (east) is to the right
    geo = geometry({"gdlat": -15.8384, "long": lon0, "azvelr": 0.0})
    assert geo.cross_m == pytest.approx(10_000.0, abs=150.0)
    assert geo.along_m == pytest.approx(-CARRY_M, abs=50.0)


def test_first_guess_points_the_thrust_at_the_target() -> None:
    short = first_guess(Geometry(-3000.0, 0.0, 0.0, 90.0))  # overshoot: the target behind
    assert short["pit4"] == 60.0 and short["yaw4"] == 0.0 and short["eta4"] == 0.3
    ahead = first_guess(Geometry(750.0, 0.0, 0.0, 90.0))
    assert ahead["pit4"] == pytest.approx(-30.0) and ahead["yaw4"] == 0.0
    right = first_guess(Geometry(0.0, 1500.0, 0.0, 90.0))
    left = first_guess(Geometry(0.0, -300.0, 0.0, 90.0))
    assert right["yaw4"] == 60.0 and left["yaw4"] == pytest.approx(-12.0)
    on_target = first_guess(Geometry(0.0, 0.0, 0.0, 90.0))
    assert on_target["eta4"] == 0.05 and on_target["pit4"] == 0.0 and on_target["yaw4"] == 0.0
    assert on_target["pitr4"] == on_target["yawr4"] == 0.0


def test_only_the_first_guess_scenario_uses_the_heuristic() -> None:
    with_fg = scenario_params("chute_thrust", NOMINAL)
    plain = scenario_params("chute_thrust_plain", NOMINAL)
    assert "pit4" in with_fg and "pit4" not in plain
    assert set(SCENARIOS) == {"baseline", "chute_thrust", "chute_thrust_plain", "hover", "oneturn"}


def test_the_sample_is_uniform_seeded_and_in_file_order() -> None:
    df = pd.DataFrame({"gdalt": np.arange(100.0)})
    a, b = sample_states(df, 10, 3), sample_states(df, 10, 3)
    assert a.equals(b) and list(a["source_index"]) == sorted(a["source_index"])
    assert not a.equals(sample_states(df, 10, 4))
    assert len(sample_states(df, 500, 0)) == 100
    with pytest.raises(MplcliError):
        sample_states(df, 0, 0)


def test_ellipse_extent_of_a_known_rectangle() -> None:
    north = np.array([0.0, 0.0, 2000.0, 2000.0])
    east = np.array([0.0, 6000.0, 0.0, 6000.0])
    assert ellipse_km(north, east) == (6.0, 2.0)


def _result(spec: SearchSpec, outcome: str, cost: float, stalled: bool = False) -> SearchResult:
    solution = {spec.independents[0].key: 0.0}
    first = (Iteration(0, cost, (0.0,), 0.0, 1),)
    return SearchResult(spec, outcome == CONVERGED, outcome, outcome, solution, cost, (0.0,),
                        first, 1, 1, stalled)  # fmt: skip


def test_a_stalled_optimization_is_polished_and_the_best_answer_kept(monkeypatch) -> None:
    spec = SearchSpec(
        method=4,
        independents=(Independent((1.0, "x", None), 0.0, -1.0, 1.0),),
        conditions=(Condition("wr", 2.0, 2.0, 0.05),),
        cost=Cost("dprng1", 2.0, -1),
    )
    answers = {4: [_result(spec, CONVERGED, 900.0, stalled=True),
                   _result(spec, CONVERGED, 0.3, stalled=True)],
               5: [_result(spec, "iteration limit", 2.0)]}  # fmt: skip
    methods: list[int] = []

    def fake(program: object, s: SearchSpec) -> SearchResult:
        methods.append(s.method)
        return answers[s.method].pop(0)

    monkeypatch.setattr(scenarios, "search", fake)
    tried = scenarios._search(None, spec)  # type: ignore[arg-type]
    assert methods == [4, 5, 4]  # the stalled answer polished by SQP, then PGA again
    stage, best = scenarios.best_answer(tried)
    assert best.cost == 0.3 and stage == "projected gradient (after SQP)"
    # an optimization whose cost settled is not polished
    methods.clear()
    answers[4] = [_result(spec, CONVERGED, 900.0)]
    assert len(scenarios._search(None, spec)) == 1 and methods == [4]  # type: ignore[arg-type]


def test_the_touchdown_decks_keep_a_newton_of_propellant() -> None:
    # the engine cuts when the propellant runs out: the thrusting decks hold at least 1 N
    # at touchdown as an end condition, where the search can see it
    touchdowns = (("scen_baseline", 6.0), ("scen_chute_thrust", 7.0), ("scen_oneturn", 499.0),
                  ("scen_hover2", 4.0))  # fmt: skip
    for template, touchdown in touchdowns:
        spec = search_spec(render_scenario(template, HOVER if "hover" in template else NOMINAL))
        assert spec is not None
        (left,) = [c for c in spec.conditions if c.name == "wprop"]
        assert left.event == touchdown and left.kind == 1
        assert left.target - left.tolerance == 1.0


def test_the_hover_guess_tilts_the_thrust_toward_the_target_then_brakes() -> None:
    north_of = dict(HOVER, gdlat=-15.8384 + 1000.0 / 3_376_000.0 * 180.0 / math.pi,
                    long=93.8023)  # fmt: skip
    g = hover_guess(north_of)  # 1 km north of the target: tilt south, no east tilt
    assert g["pit1"] == pytest.approx(HOVER_TILT_DEG, abs=0.1)
    assert g["rol1"] == pytest.approx(180.0, abs=0.1)
    assert g["pit2"] == pytest.approx(-g["pit1"]) and g["rol2"] == pytest.approx(180.0, abs=0.1)
    assert (g["pit3"], g["rol3"]) == (0.0, 180.0)
    # half the move accelerating at go tan(tilt): t2 = sqrt(L / (go tan tilt))
    accel = GO * math.tan(math.radians(HOVER_TILT_DEG))
    assert g["t2"] == pytest.approx(math.sqrt(1000.0 / accel), rel=0.01)
    west_of = dict(HOVER, gdlat=-15.8384, long=93.8023 - 0.02)  # the target lies east
    w = hover_guess(west_of)
    assert w["rol1"] == pytest.approx(180.0 + HOVER_TILT_DEG, abs=0.1)
    assert w["pit1"] == pytest.approx(0.0, abs=0.1) and w["rol2"] < 180.0
    # the vertical thrust carries the weight during the tilted phase, give or take the
    # settling to event 3
    lift = (g["eta1"] * 2800.0 - 120.0) * math.cos(math.radians(HOVER_TILT_DEG))
    assert lift == pytest.approx(HOVER["wgtsg"], rel=0.05)


def test_the_hover_deck_steers_the_thrust_by_euler_angles() -> None:
    deck = render_scenario("scen_hover2", HOVER)
    spec = search_spec(deck)
    assert spec is not None
    names = {u.key[1] for u in spec.independents}
    assert {"pitpc", "rolpc", "etapc"} <= names and not names & {"alppc", "betpc"}


def test_convergence_counts_converged_and_within_the_goal_apart() -> None:
    def row(part: str, converged: bool, miss: float, outcome: str = "x") -> dict:
        return {"part": part, "converged": converged, "miss_m": miss, "outcome": outcome}

    rows = [row("hover1", True, 50.0), row("hover1", True, 500.0), row("hover1", False, 5.0),
            row("hover2", False, float("nan"), "not run"), row("hover2", True, 100.0)]  # fmt: skip
    out = scenarios.convergence(rows)
    assert out["hover1"] == {"states": 3, "converged": 2, "within": 1, "within_m": 100.0}
    assert out["hover2"] == {"states": 1, "converged": 1, "within": 1, "within_m": 100.0}
    assert scenarios.convergence(rows, within_m=10.0)["hover2"]["within"] == 0


@pytest.mark.parametrize("metres", [0.0, 30.0, 300.0, 3000.0, 30_000.0])
def test_the_hover_guess_renders_within_the_decks_bounds_at_any_distance(metres: float) -> None:
    # a deck whose first guess lies outside its bounds is a deck error: a hover on the
    # target, or far from it, must still render
    hover = dict(HOVER, gdlat=-15.8384 + metres / 3_376_000.0 * 180.0 / math.pi, long=93.8023)
    deck = render_scenario("scen_hover2", dict(hover, **hover_guess(hover)))
    spec = search_spec(deck)
    assert spec is not None
    assert all(u.lower <= u.guess <= u.upper for u in spec.independents)


# ------------------------------------------------------------------ restarts, reach, table


def _solved(result: SearchResult, flights: int, stage: str) -> scenarios.Solved:
    return scenarios.Solved(result, None, flights, 3, stage, {}, "ok", 372.0)  # type: ignore[arg-type]


SPEC = SearchSpec(
    method=4,
    independents=(Independent((1.0, "x", None), 0.0, -1.0, 1.0),),
    conditions=(Condition("wr", 2.0, 2.0, 0.05),),
    cost=Cost("dprng1", 2.0, -1),
)


def test_the_gravity_turn_guess_brakes_at_one_rate_to_the_surface() -> None:
    # a vertical descent at 80 m/s 1000 m up: a = (80^2 - 2^2) / 2000 m/s^2 all the way
    g = scenarios.gravity_turn_guess({"velr": 80.0, "gammar": -90.0}, 1000.0, 500.0, 1660.0)
    a = (80.0**2 - 4.0) / 2000.0
    mass = 1660.0 / GO
    thrust = g["eta4"] * scenarios.THRUST_N - scenarios.BACK_PRESSURE_N
    assert thrust == pytest.approx(mass * (GO + a), rel=1e-5)
    # at 500 m the speed is sqrt(80^2 - 2 a 500) and the lander lighter by what it burned
    w5 = math.sqrt(80.0**2 - 2.0 * a * 500.0)
    burned = g["eta4"] * scenarios.THRUST_N * (80.0 - w5) / a / scenarios.ISPV_S / GO
    thrust5 = g["eta5"] * scenarios.THRUST_N - scenarios.BACK_PRESSURE_N
    assert thrust5 == pytest.approx((mass - burned) * (GO + a), rel=1e-5)
    assert g["alp4"] == g["bet4"] == g["alp5"] == g["bet5"] == 0.0
    slower = scenarios.gravity_turn_guess({"velr": 40.0, "gammar": -90.0}, 1000.0, 500.0)
    assert slower["eta4"] < g["eta4"]


def test_the_second_guess_changes_only_the_gravity_turn() -> None:
    params = scenario_params("baseline", NOMINAL)
    deck = render_scenario("scen_baseline", params)
    again = scenarios.second_guess("baseline", params, deck)
    assert again is not None
    changed = {k for k in again if again[k] != params.get(k)}
    assert changed <= {"eta4", "alp4", "bet4", "eta5", "alp5", "bet5"} and "eta4" in changed
    spec = search_spec(render_scenario("scen_baseline", again))
    assert spec is not None and all(u.lower <= u.guess <= u.upper for u in spec.independents)
    assert scenarios.second_guess("hover", scenario_params("hover", NOMINAL), deck) is None


def test_a_restart_keeps_the_better_answer_and_counts_the_flights_of_both() -> None:
    failed = _solved(_result(SPEC, "stalled", 5.0), 100, "projected gradient")
    solved = _solved(_result(SPEC, CONVERGED, 9.0), 40, "sequential quadratic programming")
    out = scenarios.better(failed, solved)
    assert out.result is solved.result and out.flights == 140 and out.iterations == 6
    assert out.stage == "second guess: sequential quadratic programming"
    kept = scenarios.better(solved, failed)
    assert kept.result is solved.result and kept.stage == "sequential quadratic programming"


def test_a_search_that_does_not_converge_is_restarted_from_the_second_guess(monkeypatch) -> None:
    decks = []
    converge_from = [2]

    def fake(deck):  # the n-th solve converges from n = converge_from on
        decks.append(deck)
        ok = len(decks) >= converge_from[0]
        return _solved(_result(SPEC, CONVERGED if ok else "stalled", 1.0), 10, "projected gradient")

    monkeypatch.setattr(scenarios, "solve_deck", fake)

    def row(scenario, part, solved, seconds, state):
        return {"converged": solved.result.converged, "stage": solved.stage,
                "flights": solved.flights}  # fmt: skip

    monkeypatch.setattr(scenarios, "_row", row)
    (row,) = scenarios.run_scenario("baseline", NOMINAL)
    assert len(decks) == 2 and row["converged"] and row["flights"] == 20
    assert row["stage"].startswith("second guess")
    first, second = (search_spec(d) for d in decks)
    assert first is not None and second is not None
    assert [u.guess for u in first.independents] != [u.guess for u in second.independents]
    decks.clear()
    converge_from[0] = 1  # a converged first answer is not restarted
    (row,) = scenarios.run_scenario("baseline", NOMINAL)
    assert len(decks) == 1 and row["flights"] == 10 and row["stage"] == "projected gradient"


def test_the_candidate_closest_to_the_end_conditions_is_picked() -> None:
    guess = hover_guess(HOVER)
    falling = dict(guess, eta1=0.0, eta2=0.0, eta3=0.0)  # free fall from 500 m
    deck = render_scenario("scen_hover2", dict(HOVER, **guess))
    assert scenarios.closest_guess(deck, [falling, guess]) == 1
    assert scenarios.closest_guess(deck, [guess, falling]) == 0
    family = scenarios.hover_candidates(HOVER)
    assert len(family) == math.prod(len(axis) for axis in scenarios.HOVER_SCAN)
    assert all(c.keys() == guess.keys() for c in family)


def test_the_hover_reach_follows_the_rocket_equation() -> None:
    r = scenarios.hover_reach(1562.0, 273.0)
    dv = scenarios.ISPV_S * GO * math.log(1562.0 / (1562.0 - 272.0))  # 1 N kept
    assert r.dv_mps == pytest.approx(dv)
    assert r.holding_m == pytest.approx(dv**2 / (8.0 * GO))
    assert r.bound_m == pytest.approx(2.0 * r.holding_m)
    assert 5000.0 < r.holding_m < 5400.0  # docs/guide/scenarios.md's 5.2 km
    assert scenarios.hover_reach(1562.0, 200.0).bound_m < r.bound_m
    assert scenarios.hover_reach(1562.0, 1.0).dv_mps == 0.0


def _table_module():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "_scenarios_table.py"
    spec = importlib.util.spec_from_file_location("_scenarios_table", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_results_table_counts_each_part_and_the_reachable_hovers(tmp_path) -> None:
    def row(part: str, state: int, ok: bool, miss: float, used: float, left: float) -> dict:
        return {"scenario": "hover" if part.startswith("hover") else part, "part": part,
                "state": state, "converged": ok, "outcome": "converged" if ok else "stalled",
                "flights": 100, "miss_m": miss, "propellant_used_n": used,
                "propellant_left_n": left, "wall_s": 2.0}  # fmt: skip

    rows = [
        row("baseline", 0, True, 3000.0, 140.0, 232.0),
        row("baseline", 1, True, 2000.0, 372.0, 0.0),  # dry
        row("hover1", 0, True, 1500.0, 99.0, 273.0),
        row("hover1", 1, True, 50_000.0, 99.0, 273.0),  # beyond any reach
        row("hover2", 0, True, 1.0, 250.0, 23.0),
        row("hover2", 1, False, 40_000.0, 273.0, 0.0),
    ]
    (tmp_path / "parts").mkdir()
    pd.DataFrame(rows).to_parquet(tmp_path / "parts" / "all_0000.parquet")
    text = _table_module().scenarios_table(tmp_path)
    lines = {line.split(" | ")[0].strip("| "): line for line in text.splitlines()}
    assert "2 / 2 (100 %)" in lines["baseline"] and lines["baseline"].split(" | ")[4] == "1"
    assert "1 / 2 (50 %)" in lines["hover2"]
    assert "1 / 1 (100 %)" in lines["hover2, reachable only"]
    assert "216 / 235" not in text and "180 / 234 (76 %)" in lines["hover2"]


def test_the_pso_comparison_counts_agreement_per_part(tmp_path) -> None:
    def pso(part: str, state: int, search: float | None, found: float | None, ok: bool) -> dict:
        return {"part": part, "state": state, "search_converged": True, "search_cost": search,
                "pso_cost": found, "pso_feasible": ok, "pso_worst_violation": 0.5,
                "search_flights": 100 + state, "pso_flights": 6000}  # fmt: skip

    rows = [
        {"scenario": "hover", "part": "hover1", "state": 0, "converged": True,
         "outcome": "converged", "flights": 100, "miss_m": 900.0, "propellant_used_n": 99.0,
         "propellant_left_n": 273.0, "wall_s": 2.0},
    ]  # fmt: skip
    (tmp_path / "scenarios" / "parts").mkdir(parents=True)
    pd.DataFrame(rows).to_parquet(tmp_path / "scenarios" / "parts" / "all_0000.parquet")
    for name, found in (
        ("hover", [pso("hover1", 0, 850.0, 852.0, True), pso("hover1", 1, 800.0, 700.0, True),
                   pso("hover1", 2, 800.0, 900.0, True), pso("hover1", 3, 800.0, 801.0, False)]),
        ("baseline", [pso("baseline", 0, None, None, True), pso("baseline", 1, None, None, False)]),
    ):  # fmt: skip
        (tmp_path / f"scenarios-pso-{name}").mkdir()
        (tmp_path / f"scenarios-pso-{name}" / "summary.json").write_text(json.dumps({"pso": found}))
    text = _table_module().scenarios_table(tmp_path / "scenarios")
    lines = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in text.splitlines()}
    # states, converged, within the conditions, within 1 %, search lower, PSO lower, flights
    assert lines["hover1"][1:7] == ["4", "4", "3", "1", "1", "1"]
    assert lines["hover1"][7] == "102, 6000 |"  # the later hover1 line: the comparison
    assert lines["baseline"][1:5] == ["2", "2", "1", "- (targeting)"]


def test_pso_solves_the_same_deck_problem_and_counts_its_flights() -> None:
    deck = render_scenario("scen_baseline", scenario_params("baseline", NOMINAL))
    check = scenarios.pso_check(deck, particles=6, epochs=3, seed=0)
    spec = search_spec(deck)
    assert spec is not None and len(check.values) == len(spec.independents)
    assert all(
        u.lower <= v <= u.upper for u, v in zip(spec.independents, check.values, strict=True)
    )
    assert check.cost is None  # a targeting deck: PSO minimizes the violations alone
    assert check.feasible == (check.worst_violation <= 1.0)
    assert 6 * 3 <= check.flights <= 6 * (3 + 1) + 2  # the swarm, the first guess, the answer
