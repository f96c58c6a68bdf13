"""A 2-state campaign with a tiny budget: end to end, interrupted and resumed, executors."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mplcli.campaign.config import load_config
from mplcli.campaign.problem import StateOutcome, StateTask
from mplcli.campaign.runner import RunSpec, Seeding, Solved, Strategy, run_campaign
from mplcli.cli import cli
from mplcli.deck import load_deck
from mplcli.engine import fly
from mplcli.errors import Interrupted, MplcliError
from mplcli.handoff.frames import velocity_components

NOMINAL = {
    "gdalt": 13247.23925, "azvelr": 102.79617, "gammar": -21.07023,
    "gdlat": -15.812887, "long": 93.666346, "velr": 501.01721,
}  # fmt: skip
TINY = {"pso": {"particles": 6, "epochs": 3}}
VOLATILE = ["seconds"]  # wall time: the only column that differs between runs


def _states() -> pd.DataFrame:
    rows = []
    for dalt, dlat, dlon in ((0.0, 0.0, 0.0), (-1500.0, -0.03, 0.05)):
        s = dict(NOMINAL, gdalt=NOMINAL["gdalt"] + dalt, gdlat=NOMINAL["gdlat"] + dlat,
                 long=NOMINAL["long"] + dlon)  # fmt: skip
        u, v, w = velocity_components(s["velr"], s["azvelr"], s["gammar"])
        s.update(ur=float(u), vr=float(v), wr=float(w))
        rows.append(s)
    df = pd.DataFrame(rows)
    df["source_index"] = np.array([17, 401], dtype=np.int64)
    return df


@pytest.fixture(scope="module")
def states_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("states") / "two.parquet"
    _states().to_parquet(path, index=False)
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted run in this process."""
    out = tmp_path_factory.mktemp("ref") / "run"
    spec = RunSpec(out, load_config(overrides=TINY), seed=11)
    result = run_campaign(spec, _states(), "two states", progress=False)
    assert result.done_now == 2 and len(result.results) == 2
    return out


def _frames(run: Path) -> dict[str, pd.DataFrame]:
    return {name: pd.read_parquet(run / f"{name}.parquet")
            for name in ("results", "trajectories", "convergence")}  # fmt: skip


def _assert_same_run(a: Path, b: Path) -> None:
    fa, fb = _frames(a), _frames(b)
    pd.testing.assert_frame_equal(
        fa["results"].drop(columns=VOLATILE), fb["results"].drop(columns=VOLATILE)
    )
    pd.testing.assert_frame_equal(fa["trajectories"], fb["trajectories"])
    pd.testing.assert_frame_equal(fa["convergence"], fb["convergence"])
    for deck in sorted((a / "decks").glob("*.inp")):
        assert deck.read_text() == (b / "decks" / deck.name).read_text()


def test_outputs_and_decks_reproduce_the_miss(reference: Path) -> None:
    res, traj, conv = _frames(reference).values()
    assert list(res["state_id"]) == [0, 1] and list(res["source_index"]) == [17, 401]
    assert set(traj["state_id"]) == {0, 1} and set(conv["state_id"]) == {0, 1}
    # epoch 0 plus 3 epochs of 6 particles, and the polish attempts' flights
    assert (res["polish_attempts"] >= 1).all() and (res["polish_flights"] >= 1).all()
    assert (res["evaluations"] == 24 + res["polish_flights"]).all()
    assert list(conv.groupby("state_id")["evaluations"].max()) == list(res["evaluations"])
    assert np.all(np.diff(conv[conv.state_id == 0]["best_cost"]) <= 0)  # a global best
    manifest = json.loads((reference / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["seed"] == 11
    assert manifest["config"]["pso"]["particles"] == 6
    for _, row in res.iterrows():
        flown = fly(load_deck(reference / "decks" / f"state_{row.state_id:03d}.inp"))
        assert flown.target_offset()["distance"] == row["miss_distance_m"]  # exactly
        assert flown.touchdown_speed_mps == row["touchdown_speed_mps"]
        assert row["cost"] == row["pso_best_cost"]  # the batch and the deck fly alike
        last = traj[traj.state_id == row.state_id].iloc[-1]
        assert last["gdalt"] == pytest.approx(2500.0, abs=1e-6)  # touchdown event


def test_interrupted_run_resumes_to_the_same_rows(tmp_path: Path, reference: Path) -> None:
    out = tmp_path / "run"
    spec = RunSpec(out, load_config(overrides=TINY), seed=11)

    def stop(_outcome: object) -> None:
        raise KeyboardInterrupt

    with pytest.raises(Interrupted):
        run_campaign(spec, _states(), "two states", progress=False, on_state_done=stop)
    assert len(pd.read_parquet(out / "results.parquet")) == 1  # collated on the way out
    assert json.loads((out / "manifest.json").read_text())["status"] == "incomplete"
    again = run_campaign(spec, _states(), "two states", progress=False)
    assert (again.done_before, again.done_now) == (1, 1)
    _assert_same_run(reference, out)
    third = run_campaign(spec, _states(), "two states", progress=False)
    assert third.done_now == 0 and len(third.results) == 2  # nothing duplicated


def test_resume_with_another_configuration_is_refused(tmp_path: Path, reference: Path) -> None:
    out = tmp_path / "run"
    run_campaign(RunSpec(out, load_config(overrides=TINY), seed=11), _states().iloc[:1],
                 "one state", progress=False)  # fmt: skip
    other = load_config(overrides={"pso": {"particles": 6, "epochs": 4}})
    with pytest.raises(MplcliError, match="different config_sha256"):
        run_campaign(RunSpec(out, other, seed=11), _states().iloc[:1], "one", progress=False)
    with pytest.raises(MplcliError, match="different seed"):
        run_campaign(RunSpec(out, load_config(overrides=TINY), seed=12), _states().iloc[:1],
                     "one", progress=False)  # fmt: skip
    forced = run_campaign(RunSpec(out, other, seed=11, force=True), _states().iloc[:1], "one",
                          progress=False)  # fmt: skip
    assert forced.done_now == 1 and int(forced.results["epochs"].iloc[0]) == 4


def test_process_pool_and_dask_match_in_process(tmp_path: Path, reference: Path) -> None:
    config = load_config(overrides=TINY)
    pool = tmp_path / "pool"
    run_campaign(RunSpec(pool, config, seed=11, workers=2), _states(), "two", progress=False)
    _assert_same_run(reference, pool)
    dask = tmp_path / "dask"
    spec = RunSpec(dask, config, seed=11, workers=2, executor="dask", dask_processes=False)
    run_campaign(spec, _states(), "two", progress=False)
    _assert_same_run(reference, dask)


def test_cli_optimize_and_report(tmp_path: Path, states_file: Path) -> None:
    out = tmp_path / "cli"
    runner = CliRunner()
    args = ["optimize", str(states_file), "-o", str(out), "--particles", "6", "--epochs",
            "3", "--seed", "11", "--workers", "1", "--quiet"]  # fmt: skip
    done = runner.invoke(cli, args)
    assert done.exit_code == 0, done.output
    assert "2/2 states done" in done.output
    rep = runner.invoke(cli, ["report", str(out), "--json", "--plots", str(tmp_path / "p")])
    assert rep.exit_code == 0, rep.output
    summary = json.loads(rep.stdout)
    counts = {r["criterion"]: r["count"] for r in summary["table3"]}
    assert counts["<= 1 km"] + counts["> 1 km"] == 2
    assert [r["seed_share_pct"] for r in summary["table3"]] == [86.8, 89.5, 93.4, 6.6]
    pngs = sorted(p.name for p in (tmp_path / "p").rglob("*.png"))
    assert pngs == ["convergence.png", "footprints.png", "state_000.png", "state_001.png",
                    "tracks.png"]  # fmt: skip
    text = runner.invoke(cli, ["report", str(out)])
    assert "Table 3" in text.output and "worst states" in text.output
    assert f"mplcli reach {out}" in text.output  # the hint: both states missed


def test_bad_options_are_user_errors(tmp_path: Path, states_file: Path) -> None:
    runner = CliRunner()
    bad = runner.invoke(cli, ["optimize", str(states_file), "-o", str(tmp_path / "x"),
                              "--workers", "0"])  # fmt: skip
    assert isinstance(bad.exception, MplcliError) and "--workers" in str(bad.exception)
    cfg = tmp_path / "c.toml"
    cfg.write_text("[pso]\nparticels = 3\n")
    bad = runner.invoke(cli, ["optimize", str(states_file), "-o", str(tmp_path / "y"),
                              "--config", str(cfg)])  # fmt: skip
    assert isinstance(bad.exception, MplcliError) and "particels" in str(bad.exception)
    missing = runner.invoke(cli, ["report", str(tmp_path / "nothing")])
    assert isinstance(missing.exception, MplcliError)


def test_stalled_swarms_restart_until_the_epochs_are_used() -> None:
    from mplcli.campaign.problem import run_swarm

    config = load_config(overrides={"pso": {"particles": 4, "epochs": 10,
                                            "restart_stall_epochs": 2}})  # fmt: skip
    calls: list[int] = []

    def flat(x: np.ndarray) -> np.ndarray:  # every position costs the same: always stalled
        calls.append(x.shape[0])
        return np.ones(x.shape[0])

    run = run_swarm(flat, config, np.random.default_rng(0))  # type: ignore[arg-type]
    # a run stops once its best has not fallen by 5 % over 2 epochs: after 3 epochs
    # (epochs 3, 3, 3, 1 of the 10), so 3 restarts
    assert (run.epochs, run.restarts, run.stop_reason) == (10, 3, "max_epochs")
    assert run.evaluations == sum(calls) == 4 * 4 + 10 * 4


def test_reach_verdicts_need_a_hit_or_a_clear_miss() -> None:
    from mplcli.campaign.reach import ReachOptions, verdict

    opts = ReachOptions(tolerance_m=10.0, out_of_reach_m=500.0)
    assert verdict(np.array([5000.0, 9.0]), opts) == "reachable"
    assert verdict(np.array([1000.0, 620.0, 3000.0]), opts) == "out of reach"
    assert verdict(np.array([1000.0, 130.0, 147.0]), opts) == "undecided"  # maybe stuck
    with pytest.raises(MplcliError):
        ReachOptions(tolerance_m=600.0)


def test_relaxed_search_tells_reachable_from_overshot_states() -> None:
    from mplcli.campaign.reach import ReachOptions, ReachTask, search_state

    config = load_config()
    opts = ReachOptions(particles=12, epochs=25, seeds=2)
    near = search_state(ReachTask(0, NOMINAL, 3, config, opts)).row
    # 1.8 km east of the target at 10.6 km, flying east at 460 m/s: the ballistic chute
    # carries it ~3 km past the target before the parafoil can turn back
    past = dict(NOMINAL, gdalt=10635.0, gdlat=-15.8384, long=93.8023 + 0.031, velr=460.0)
    searched = search_state(ReachTask(0, past, 3, config, opts))
    far, points = searched.row, searched.points
    assert near["relaxed_miss_m"] < 300.0
    assert far["verdict"] == "out of reach" and far["relaxed_miss_m"] > 2000.0
    assert far["target_ahead_m"] < far["firewire_ahead_m"]  # target behind the firewire
    # the footprint: every admissible touchdown of both seeds; its closest is the minimum
    assert set(points["seed"]) == {0, 1} and len(points) <= far["evaluations"]
    closest = float(np.hypot(points["north_m"], points["east_m"]).min())
    assert closest == pytest.approx(far["relaxed_miss_m"], rel=1e-3)


def test_reach_resumes_refuses_other_options_and_feeds_the_report(
    tmp_path: Path, reference: Path
) -> None:
    import shutil

    from mplcli.campaign.reach import ReachOptions, run_reach

    run = tmp_path / "run"
    shutil.copytree(reference, run)
    opts = ReachOptions(particles=6, epochs=4, seeds=2)
    first = run_reach(run, opts, seed=5, progress=False)
    results = pd.read_parquet(run / "results.parquet")
    assert list(first["state_id"]) == [0, 1]  # the tiny campaign missed both
    # a relaxation: never worse than the campaign's own best (its first seed starts there)
    campaign = results.set_index("state_id")["miss_distance_m"]
    assert (first["relaxed_miss_m"].to_numpy() <= campaign.to_numpy() * (1 + 1e-9)).all()
    (run / "reach" / "state_001.parquet").unlink()  # as if killed while state 1 flew
    again = run_reach(run, opts, seed=5, workers=2, progress=False)
    pd.testing.assert_frame_equal(first.drop(columns=VOLATILE), again.drop(columns=VOLATILE))
    with pytest.raises(MplcliError, match="--force"):
        run_reach(run, ReachOptions(particles=6, epochs=5, seeds=2), seed=5, progress=False)
    runner = CliRunner()
    done = runner.invoke(cli, ["reach", str(run), "--epochs", "5", "--particles", "6",
                               "--seeds", "2", "--force", "--quiet", "--plot",
                               str(tmp_path / "reach.png")])  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "2 states searched" in done.output and (tmp_path / "reach.png").stat().st_size > 0
    rep = runner.invoke(cli, ["report", str(run), "--json"])
    summary = json.loads(rep.stdout)
    among = summary["reachable"]
    assert among["states"] + among["out_of_reach"] == 2
    assert all("verdict" in w["reach"] for w in summary["worst"])


def test_restarted_swarms_fly_at_the_restart_velocity_limit() -> None:
    from mplcli.campaign.problem import run_swarm

    config = load_config(overrides={"pso": {
        "particles": 4, "epochs": 10, "restart_stall_epochs": 2,
        "max_velocity_fraction": 0.001, "restart_velocity_fraction": 0.5}})  # fmt: skip
    calls: list[np.ndarray] = []

    def flat(x: np.ndarray) -> np.ndarray:
        calls.append(np.array(x, copy=True))
        return np.ones(x.shape[0])

    run_swarm(flat, config, np.random.default_rng(0))  # type: ignore[arg-type]
    lower, upper = config.space.arrays()
    # swarms of 4, 4, 4 and 2 calls (initial positions + one per epoch), as above
    steps = [np.abs(np.diff(np.stack(calls[a:b]), axis=0)) / (upper - lower)
             for a, b in ((0, 4), (4, 8), (8, 12))]  # fmt: skip
    assert steps[0].max() <= 0.001 + 1e-12  # the first (warm) swarm crawls
    assert min(s.max() for s in steps[1:]) > 0.05  # restarts fly at the cold limit
    with pytest.raises(MplcliError, match="restart_velocity_fraction"):
        load_config(overrides={"pso": {"restart_velocity_fraction": 2.0}})


def test_a_stop_callback_ends_the_run_across_restarts() -> None:
    from mplcli.campaign.problem import run_swarm

    config = load_config(overrides={"pso": {"particles": 4, "epochs": 10,
                                            "restart_stall_epochs": 2}})  # fmt: skip
    seen: list[int] = []

    def stop(progress: object) -> bool:
        seen.append(1)
        return len(seen) == 5

    run = run_swarm(lambda x: np.ones(x.shape[0]), config, np.random.default_rng(0),  # type: ignore[arg-type]
                    stop=stop)  # fmt: skip
    # the first swarm stalls after 3 epochs; the restarted one is stopped after its 2nd
    assert (run.epochs, run.restarts, run.stop_reason) == (5, 1, "callback")


class _Ordered(Strategy):
    """Backwards, each state seeded with as many particles as states solved before it."""

    label = "test"

    def __init__(self) -> None:
        self.calls: list[tuple[int, list[int]]] = []

    def order(self, tasks: Sequence[StateTask]) -> Sequence[int]:
        return [t.state_id for t in reversed(tasks)]

    def seeds(self, task: StateTask, solved: Solved) -> Seeding:
        self.calls.append((task.state_id, list(solved)))
        if not solved:
            return Seeding(None, {"seeded_from": -1})
        return Seeding(np.zeros((len(solved), 25)), {"seeded_from": list(solved)[-1]})

    def solve(self, task: StateTask) -> StateOutcome:
        seeds = 0 if task.seed_positions is None else len(task.seed_positions)
        row: dict[str, object] = {"state_id": task.state_id, "miss_distance_m": 5.0 * seeds,
                                  "seeds": seeds}  # fmt: skip
        frame = pd.DataFrame({"state_id": [task.state_id], "x": [1.0]})
        return StateOutcome(task.state_id, row, frame, frame, f"deck {task.state_id}\n")

    def identity(self) -> dict[str, object]:
        return {"strategy": "backwards"}


def test_a_strategy_orders_and_seeds_the_states(tmp_path: Path) -> None:
    states = pd.concat([_states(), _states()], ignore_index=True)
    spec = RunSpec(tmp_path / "run", load_config(overrides=TINY), seed=1)
    first = _Ordered()

    def stop(outcome: StateOutcome) -> None:
        if outcome.state_id == 2:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted):
        run_campaign(spec, states, "four", progress=False, on_state_done=stop, strategy=first)
    assert first.calls == [(3, []), (2, [3])]
    resumed = _Ordered()
    result = run_campaign(spec, states, "four", progress=False, strategy=resumed)
    # the done states come first, in the strategy's order, then each as it is solved
    assert resumed.calls == [(1, [3, 2]), (0, [3, 2, 1])]
    res = result.results
    assert list(res["state_id"]) == [0, 1, 2, 3]  # collated in state order
    assert list(res["seeds"]) == [3, 2, 1, 0] and list(res["seeded_from"]) == [1, 2, 3, -1]
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["identity"]["strategy"] == "backwards" and manifest["status"] == "complete"
    with pytest.raises(MplcliError, match="different strategy"):
        run_campaign(spec, states, "four", progress=False)  # the default strategy's identity


def test_table3_counts_every_state_and_excludes_only_proven_ones(reference: Path) -> None:
    from mplcli.campaign.summary import format_report, summarize, table3_rows

    results = pd.read_parquet(reference / "results.parquet")
    manifest = json.loads((reference / "manifest.json").read_text())
    target = manifest["config"]["target"]
    fake = results.copy()
    fake.loc[0, "miss_distance_m"] = 0.5  # state 0 met the goal, state 1 did not
    fake.loc[0, "touchdown_speed_mps"] = 0.5
    # the relaxed search calls state 1 out of reach, the footprint bound does not
    reach = pd.DataFrame({"state_id": [1], "verdict": ["out of reach"],
                          "footprint_verdict": ["inside the bound"]})  # fmt: skip
    lines = table3_rows(fake, target, reach)
    assert lines["goal_all"] == {"count": 1, "states": 2, "share_pct": 50.0}
    assert lines["goal_reachable"]["states"] == 2  # a search alone excludes nothing
    assert sum(r["count"] for r in lines["all"] if r["criterion"] in ("<= 1 km", "> 1 km")) == 2
    reach["footprint_verdict"] = "provably out of reach"
    proven = table3_rows(fake, target, reach)
    assert proven["proven_out_of_reach"] == [1]
    assert proven["goal_all"]["states"] == 2 and proven["goal_all"]["share_pct"] == 50.0
    assert proven["goal_reachable"] == {"count": 1, "states": 1, "share_pct": 100.0}
    text = format_report(summarize(fake, manifest, reach=reach.assign(
        relaxed_miss_m=1e4, seed_minima_m="1e4", target_ahead_m=0.0, firewire_ahead_m=0.0,
        controls_at_bounds=""), target=target))  # fmt: skip
    all_line = text.index("goal (<= 1 m, <= 1 m/s), all 2 states: 50.0 %")
    assert all_line < text.index("reachable subset (1 proven out of reach")  # all first
