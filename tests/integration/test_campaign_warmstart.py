"""Warm-start seeds (clusters from per-state streams, nearest donors) and the continuation
campaign (tree order, donors solved first, resumable, readable by train-ann)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mplcli.campaign.config import load_config
from mplcli.campaign.continuation import ContinuationSpec, run, tree_order
from mplcli.campaign.problem import StateOutcome, SwarmCost, state_program
from mplcli.campaign.warmstart import (
    Donors,
    WarmStartOptions,
    cluster,
    seed_positions,
    state_generator,
)
from mplcli.cli import cli
from mplcli.errors import Interrupted, MplcliError
from mplcli.generators.runs import SPHERICAL, STATE_VECTOR, load_run
from mplcli.handoff.states import load_states
from mplcli.mission.controls import NAMES

TINY = {"pso": {"particles": 6, "epochs": 3}}


def test_cluster_is_the_centre_and_a_seeded_ball_inside_the_box() -> None:
    lower, upper = np.zeros(25), np.full(25, 10.0)
    centre = np.full(25, 5.0)
    centre[0] = 12.0  # outside: clipped
    a = cluster(centre, 2001, 0.02, (lower, upper), state_generator(7, 3))
    b = cluster(centre, 2001, 0.02, (lower, upper), state_generator(7, 3))
    c = cluster(centre, 2001, 0.02, (lower, upper), state_generator(7, 4))
    np.testing.assert_array_equal(a, b)  # same seed and state: same seeds
    assert not np.array_equal(a, c)  # another state: another stream
    assert a.shape == (2001, 25) and a[0, 0] == 10.0 and (a[0, 1:] == 5.0).all()
    assert (a >= lower).all() and (a <= upper).all()
    # the ball's spread is 2 % of the 10-wide range (unclipped columns; 2000 draws: +-4 %)
    np.testing.assert_allclose(a[1:, 1:].std(axis=0).mean(), 0.2, rtol=0.04)
    # a state's seeds do not depend on which other states are seeded with it
    opts = WarmStartOptions(4, 0.01, None)
    many = seed_positions(np.tile(centre, (3, 1)), [0, 1, 2], opts, 7, (lower, upper))
    alone = seed_positions(centre[None, :], [2], opts, 7, (lower, upper))
    np.testing.assert_array_equal(many[2], alone[0])
    with pytest.raises(MplcliError, match="seed count"):
        WarmStartOptions(0)
    with pytest.raises(MplcliError, match="velocity"):
        WarmStartOptions(4, 0.01, 0.0)


def test_donors_are_nearest_in_scaled_distance() -> None:
    vectors = np.zeros((3, 6))
    vectors[1, 0] = 1.0  # 1 unit along a component whose scale is 1
    vectors[2, 1] = 50.0  # 50 units along a component whose scale is 100: 0.5 scaled
    donors = Donors.build(vectors, np.arange(75.0).reshape(3, 25), np.array([1, 100, 1, 1, 1, 1]))
    query = np.zeros((2, 6))
    query[0, 0] = 0.9  # 0.1 from donor 1, 0.9 from donor 0, ~1.0 from donor 2
    query[1, 0], query[1, 1] = 0.6, 40.0  # 0.72 from 0, 0.57 from 1, 0.61 from 2
    assert donors.nearest(query).tolist() == [1, 1]
    query[1, 0] = 0.4  # now 0.57 from 0, 0.72 from 1, 0.41 from 2
    assert donors.nearest(query).tolist() == [1, 2]
    # the k nearest, nearest first (at most all donors)
    assert donors.nearest(query, 2).tolist() == [[1, 0], [2, 0]]
    assert donors.nearest(query, 5).tolist() == [[1, 0, 2], [2, 0, 1]]


def test_tree_order_is_a_minimum_spanning_tree_from_the_middle() -> None:
    rng = np.random.default_rng(5)
    x = rng.normal(size=(40, 3))
    order, parent = tree_order(x)
    assert sorted(order.tolist()) == list(range(40))
    root = int(np.argmin(((x - x.mean(0)) ** 2).sum(1)))
    assert order[0] == root and parent[root] == -1
    position = np.empty(40, int)
    position[order] = np.arange(40)
    assert all(position[parent[i]] < position[i] for i in range(40) if i != root)
    # the tree's length is the MST's (scipy's minimum_spanning_tree as the reference)
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial.distance import cdist

    length = sum(np.linalg.norm(x[i] - x[parent[i]]) for i in range(40) if i != root)
    assert length == pytest.approx(minimum_spanning_tree(cdist(x, x)).sum(), rel=1e-12)
    # points on a line: from the middle, always the shortest edge out of the tree
    line = np.array([[0.0], [1.0], [2.1], [3.3], [4.6]])
    order, parent = tree_order(line)
    assert order.tolist() == [2, 1, 0, 3, 4]
    assert parent.tolist() == [1, 2, -1, 2, 3]


@pytest.fixture(scope="module")
def states_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    states, _ = load_states(None)
    path = tmp_path_factory.mktemp("states") / "four.parquet"
    states.iloc[[0, 5, 9, 14]].reset_index(drop=True).to_parquet(path)
    return path


def test_continuation_seeds_each_state_from_a_solved_neighbour(
    states_file: Path, tmp_path: Path
) -> None:
    table, label = load_states(states_file)
    config = load_config(overrides=TINY)
    # every state counts as solved (a 3-epoch swarm lands nowhere near the target)
    spec = ContinuationSpec(tmp_path / "c", config, seed=2, warm=WarmStartOptions(6, 0.01, 0.05),
                            success_m=1e9, success_mps=1e9)  # fmt: skip
    done: list[int] = []

    def stop_after_two(outcome: StateOutcome) -> None:
        done.append(outcome.state_id)
        if len(done) == 2:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted):
        run(spec, table, label, progress=False, on_state_done=stop_after_two)
    resumed = run(spec, table, label, progress=False)
    assert resumed.done_before == 2 and resumed.done_now == 2
    res = resumed.results.set_index("state_id")
    vectors = table[list(STATE_VECTOR)].to_numpy(float)
    order, _ = tree_order(vectors / vectors.std(axis=0))
    assert done == order[:2].tolist()
    assert res.loc[order[0], "continuation_mode"] == "cold"
    assert res.loc[order[0], "continuation_donor"] == -1
    position = {int(s): k for k, s in enumerate(order)}
    for sid in order[1:]:
        donor = int(res.loc[sid, "continuation_donor"])
        assert res.loc[sid, "continuation_mode"] == "warm" and position[donor] < position[sid]
        # the donor's controls are particle 1 of the first epoch: the swarm starts no worse
        state = {k: float(table[k].iloc[sid]) for k in SPHERICAL}
        warm = spec.warm_config()
        donor_x = res.loc[donor, list(NAMES)].to_numpy(float)[None, :]
        seed_cost = SwarmCost(state_program(state, warm), warm).breakdowns(donor_x)[0].cost
        conv = pd.read_parquet(tmp_path / "c" / "convergence.parquet")
        first = conv[conv["state_id"] == sid]["best_cost"].iloc[0]
        assert first <= seed_cost
    # an uninterrupted run computes the same controls (resume-independent)
    again = run(ContinuationSpec(tmp_path / "d", config, 2, WarmStartOptions(6, 0.01, 0.05),
                                 1e9, 1e9), table, label, progress=False)  # fmt: skip
    a = again.results.set_index("state_id").loc[res.index, list(NAMES)].to_numpy()
    np.testing.assert_array_equal(a, res[list(NAMES)].to_numpy())
    manifest = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    assert manifest["continuation"]["warm_config"]["pso"]["max_velocity_fraction"] == 0.05
    assert len(load_run(tmp_path / "c")) == 4  # train-ann reads it like any campaign
    # other warm-start options: another campaign identity, refused without --force
    with pytest.raises(MplcliError, match="different"):
        run(ContinuationSpec(tmp_path / "c", config, 2, WarmStartOptions(5, 0.01, 0.05),
                             1e9, 1e9), table, label, progress=False)  # fmt: skip


def test_campaign_as_warm_start_source(states_file: Path, tmp_path: Path) -> None:
    """A campaign lends its successful states' controls; one without any is refused."""
    from mplcli.campaign.warmstart import campaign_donors

    camp = tmp_path / "camp"
    pso_only = tmp_path / "pso_only.toml"  # no polish: this budget then lands no state
    pso_only.write_text("[polish]\nenabled = false\n")
    r = CliRunner().invoke(cli, ["optimize", str(states_file), "-o", str(camp), "--particles",
                                 "6", "--epochs", "2", "--workers", "1", "--quiet",
                                 "--config", str(pso_only)])  # fmt: skip
    assert r.exit_code == 0, r.output
    config = load_config(overrides=TINY)
    donors = campaign_donors([camp], config.target, miss_m=1e9, speed_mps=1e9)
    results = pd.read_parquet(camp / "results.parquet")
    table, _ = load_states(states_file)
    # each state's nearest donor is itself: its own optimized controls
    rows = donors.nearest(table[list(STATE_VECTOR)].to_numpy(float))
    np.testing.assert_array_equal(donors.controls[rows], results[list(NAMES)].to_numpy())
    r = CliRunner().invoke(cli, ["optimize", str(states_file), "-o", str(tmp_path / "w"),
                                 "--particles", "6", "--epochs", "2", "--workers", "1",
                                 "--quiet", "--warm-start", str(camp)])  # fmt: skip
    assert isinstance(r.exception, MplcliError) and "no state landed within 10 m" in str(
        r.exception
    )
    with pytest.raises(MplcliError, match="aims at"):
        campaign_donors([camp], {"lonref": 0.0, "latrefgd": 0.0, "altref": 0.0})


def test_bench_summary_counts_unreached_states_as_the_budget() -> None:
    from mplcli.bench.warmstart import summarize

    table = pd.DataFrame({"cold_evaluations": [100.0, np.nan, np.nan],
                          "warm_evaluations": [10.0, 20.0, np.nan]})  # fmt: skip
    s = summarize(table, 1000)
    # all states: 2,100 / 3 cold against 1,030 / 3 warm
    assert s["mean_ratio"] == pytest.approx(2100 / 1030)
    assert s["cold_median_evaluations"] == 1000 and s["warm_median_evaluations"] == 20
    # the state neither arm reached is left out of the second mean: 1,100 / 2 against 30 / 2
    assert s["reached_states"] == 2 and s["mean_ratio_reached"] == pytest.approx(1100 / 30)
    # per-state ratios only where both arms reached
    assert s["median_state_ratio"] == pytest.approx(10.0)
