"""``mplcli closed-loop`` flown end to end on a few states x a few dispersed cases: the same
rows on 1 or 2 workers, an interrupted run resumes to the rows of an uninterrupted one, a
rerun with other options is refused naming the option, and a case re-flown alone with
``mplcli run DECK --set ...`` lands where the batch put it."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import mplcli.mission.closedloop as closedloop
from mplcli.handoff.states import load_states
from tests.fixtures.cli import NoCapture, run

STATES = 2
CASES = 2


@pytest.fixture(scope="module")
def states_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    table, _ = load_states(None)
    path = tmp_path_factory.mktemp("states") / "states.parquet"
    table.iloc[[0, 7]].reset_index(drop=True).to_parquet(path)
    return path


def _fly(capsys, states: Path, out: Path, *more: str) -> tuple[int, str, str]:
    return run(capsys, "closed-loop", str(states), "-o", str(out), "--cases-per-state",
               str(CASES), "--quiet", "--no-plots", *more)  # fmt: skip


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory: pytest.TempPathFactory, states_file: Path) -> Path:
    out = tmp_path_factory.mktemp("one") / "run"
    capsys = NoCapture()
    code, _, err = _fly(capsys, states_file, out, "--workers", "1")
    assert code == 0, err
    return out


def _rows(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


def test_the_run_holds_one_row_per_state_and_case(one_worker: Path) -> None:
    rows = _rows(one_worker)
    assert len(rows) == STATES * CASES
    assert list(rows["guidance"].unique()) == ["open"]
    assert sorted(zip(rows["state"], rows["case"], strict=True)) == [
        (s, c) for s in range(STATES) for c in range(CASES)
    ]
    assert list(rows["case_index"]) == [s * closedloop.CASE_STRIDE + c
                                        for s in range(STATES) for c in range(CASES)]  # fmt: skip
    # dispersed cases land in different places: the draws reach the flight
    assert rows["miss_m"].nunique() == len(rows)
    speed = np.sqrt(rows["touchdown_north_mps"] ** 2 + rows["touchdown_east_mps"] ** 2
                    + rows["touchdown_down_mps"] ** 2)  # fmt: skip
    assert np.allclose(speed, rows["touchdown_speed_mps"], rtol=1e-9)
    assert (rows["propellant_used_n"] + rows["propellant_left_n"]).between(0, 372.0 + 1e-6).all()
    report = json.loads((one_worker / "report.json").read_text())
    assert report["guidance"]["open"]["cases"] == STATES * CASES


def test_the_undispersed_case_lands_where_the_state_s_deck_does(one_worker: Path) -> None:
    from mplcli.deck import load_deck
    from mplcli.engine import compile_deck, fly
    from mplcli.mission.dispersed import disperse, load_descent_dispersions

    rows = _rows(one_worker)
    for state, mine in rows.groupby("state"):
        deck = load_deck(one_worker / "decks" / f"state_{state:04d}.inp")
        dispersed = disperse(deck, load_descent_dispersions().with_seed(0))
        nominal = fly(compile_deck(dispersed.case_deck(dispersed.dispersions.nominal_case())))
        assert mine["nominal_miss_m"].nunique() == 1
        assert mine["nominal_miss_m"].iloc[0] == nominal.target_offset()["distance"]
        assert mine["nominal_touchdown_speed_mps"].iloc[0] == nominal.final["velr"]
        # the deck's own tables, read on the dispersion grid, agree to round-off; the
        # open loop's hover at 0.5 m/s above the ground grows that to a fraction of a metre
        plan = fly(compile_deck(deck), record=False).target_offset()["distance"]
        assert abs(mine["nominal_miss_m"].iloc[0] - plan) < 2.0
        assert (abs(mine["miss_m"] - plan) > 2.0).all()  # the dispersions moved it more


def test_two_workers_give_the_rows_of_one(capsys, tmp_path: Path, states_file: Path,
                                          one_worker: Path) -> None:  # fmt: skip
    out = tmp_path / "two"
    code, _, err = _fly(capsys, states_file, out, "--workers", "2")
    assert code == 0, err
    pd.testing.assert_frame_equal(_rows(out), _rows(one_worker))


def test_an_interrupted_run_resumes_to_the_rows_of_an_uninterrupted_one(
    capsys, monkeypatch: pytest.MonkeyPatch, tmp_path: Path, states_file: Path, one_worker: Path
) -> None:
    out = tmp_path / "stopped"
    real = closedloop.run

    def stop_after_one(spec, tasks, decks, on_state_done=None):  # type: ignore[no-untyped-def]
        def interrupt(outcome: closedloop.StateOutcome) -> None:
            raise KeyboardInterrupt

        return real(spec, tasks, decks, interrupt)

    monkeypatch.setattr(closedloop, "run", stop_after_one)
    code, _, err = _fly(capsys, states_file, out, "--workers", "1")
    assert code == 130
    assert f"interrupted: 1 of {STATES} states saved" in err
    assert len(_rows(out)) == CASES  # the saved state was collated
    monkeypatch.setattr(closedloop, "run", real)
    code, _, err = _fly(capsys, states_file, out, "--workers", "1")
    assert code == 0, err
    pd.testing.assert_frame_equal(_rows(out), _rows(one_worker))


def test_a_rerun_with_other_options_is_refused_naming_the_option(
    capsys, tmp_path: Path, states_file: Path, one_worker: Path
) -> None:
    before = {p: p.read_bytes() for p in one_worker.rglob("*") if p.is_file()}
    code, out, err = _fly(capsys, states_file, one_worker, "--seed", "3")
    assert code == 2 and out == ""
    assert "--seed 0 there, 3 here" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "closed-loop", str(states_file), "-o", str(one_worker),
                       "--cases-per-state", "3", "--quiet", "--no-plots")  # fmt: skip
    assert code == 2 and "--cases-per-state 2 there, 3 here" in err
    after = {p: p.read_bytes() for p in one_worker.rglob("*") if p.is_file()}
    assert after == before


def test_a_case_re_flown_alone_lands_where_the_batch_put_it(
    capsys, tmp_path: Path, one_worker: Path
) -> None:
    report = json.loads((one_worker / "report.json").read_text())
    worst = report["worst"]["open"][0]
    words = shlex.split(worst["refly"])
    assert words[:2] == ["mplcli", "run"]
    alone = tmp_path / "alone.parquet"
    code, _, err = run(capsys, *words[1:], "-o", str(alone), "--json")
    assert code == 0, err
    final = pq.read_table(alone).to_pandas().iloc[-1]
    rows = _rows(one_worker)
    row = rows[(rows["state"] == worst["state"]) & (rows["case"] == worst["case"])].iloc[0]
    assert final["time"] == row["flight_time_s"]
    assert final["ur"] == row["touchdown_north_mps"]
    assert final["vr"] == row["touchdown_east_mps"]
    assert final["wr"] == row["touchdown_down_mps"]
    assert final["wprop"] == row["propellant_left_n"]


def _fake_campaign(root: Path, states: pd.DataFrame, controls: np.ndarray) -> Path:
    """A campaign directory as ``mplcli optimize`` leaves it, holding ``controls``."""
    from mplcli.mission.controls import DEFAULT_TARGET, NAMES
    from mplcli.pipeline.columns import HANDOFF

    root.mkdir(parents=True)
    (root / "manifest.json").write_text(json.dumps({
        "kind": "mplcli optimize campaign", "config": {"target": DEFAULT_TARGET},
        "states": {"count": len(states)}, "status": "complete"}))  # fmt: skip
    res = pd.DataFrame({f"initial_{c}": states[c].to_numpy(float) for c in HANDOFF})
    res.insert(0, "state_id", np.arange(len(states)))
    for j, name in enumerate(NAMES):
        res[name] = controls[:, j]
    res["miss_distance_m"] = 0.0
    res["touchdown_speed_mps"] = 0.0
    res.to_parquet(root / "results.parquet")
    return root


def test_a_campaign_s_controls_fly_as_given_and_a_state_it_lacks_is_refused(
    capsys, tmp_path: Path, states_file: Path, one_worker: Path
) -> None:
    from mplcli.commands.closed_loop import _controls

    table, _ = load_states(states_file)
    given, _, _ = _controls("bundled", table)
    # the campaign holds the states in another order: each row finds its own
    campaign = _fake_campaign(tmp_path / "campaign", table.iloc[::-1], given[::-1])
    out = tmp_path / "from_campaign"
    code, _, err = _fly(capsys, states_file, out, "--workers", "1", "--controls", str(campaign),
                        "--compare", str(one_worker))  # fmt: skip
    assert code == 0, err
    mine, theirs = _rows(out), _rows(one_worker)
    for col in ("miss_m", "touchdown_speed_mps", "propellant_used_n"):
        assert np.array_equal(mine[col], theirs[col]), col
    # the compared run's guidance sits beside this one's in the report
    report = json.loads((out / "report.json").read_text())["guidance"]
    assert list(report) == ["open", f"open [{one_worker.name}]"]
    assert report["open"]["miss_m"] == report[f"open [{one_worker.name}]"]["miss_m"]
    # a run of other cases is no comparison
    code, _, err = _fly(capsys, states_file, out, "--controls", str(campaign), "--compare",
                        str(tmp_path / "none"))  # fmt: skip
    assert code == 2 and "--compare" in err and "no such directory" in err
    lacking = _fake_campaign(tmp_path / "one_state", table.iloc[:1], given[:1])
    code, _, err = _fly(capsys, states_file, tmp_path / "refused", "--controls", str(lacking))
    assert code == 2 and "STATES row 1 is not one of the campaign's 1 solved states" in err
    assert not (tmp_path / "refused").exists()


def test_trajectories_on_request_end_where_the_rows_say(
    capsys, tmp_path: Path, states_file: Path, one_worker: Path
) -> None:
    out = tmp_path / "with_records"
    code, _, err = _fly(capsys, states_file, out, "--workers", "1", "--trajectories")
    assert code == 0, err
    rows = _rows(out)
    pd.testing.assert_frame_equal(rows, _rows(one_worker))  # the records change nothing
    traj = pd.read_parquet(out / "trajectories.parquet")
    for _, row in rows.iterrows():
        mine = traj[(traj["state"] == row["state"]) & (traj["case"] == row["case"])]
        assert mine["time"].is_monotonic_increasing
        last = mine.iloc[-1]
        assert last["time"] == row["flight_time_s"] and last["ur"] == row["touchdown_north_mps"]
        used = -np.diff(mine["wprop"].to_numpy())
        assert used[used > 0].sum() == pytest.approx(row["propellant_used_n"], rel=1e-12)
    # the same guidance without records is another run: refused, naming the option
    code, _, err = _fly(capsys, states_file, out, "--workers", "1")
    assert code == 2 and "--trajectories True there, False here" in err


def test_a_closed_loop_case_re_flown_alone_lands_where_the_batch_put_it(
    capsys, tmp_path: Path, states_file: Path, one_worker: Path
) -> None:
    laws = [g for g in closedloop.guidance_laws() if g != closedloop.OPEN]
    assert laws, "no closed-loop law to fly"
    both = tmp_path / "both"
    shutil.copytree(one_worker, both)
    code, _, err = _fly(capsys, states_file, both, "--workers", "1", "--guidance", laws[0],
                        "--rate", "5")  # fmt: skip
    assert code == 0, err
    rows = _rows(both)
    assert set(rows["guidance"]) == {"open", laws[0]}  # beside the open loop, same cases
    guided = rows[rows["guidance"] == laws[0]]
    assert (guided["guidance_cycles"] > 0).all() and (guided["rate_hz"] == 5.0).all()
    # the guidance's own compute time, measured per cycle; none where no guidance flew
    per_cycle = guided["guidance_us_per_cycle"].to_numpy(float)
    assert np.isfinite(per_cycle).all() and (per_cycle > 0).all()
    assert rows[rows["guidance"] == "open"]["guidance_us_per_cycle"].isna().all()
    assert report_median_us(both, laws[0]) == pytest.approx(np.median(per_cycle))
    report = json.loads((both / "report.json").read_text())
    worst = report["worst"][laws[0]][0]
    words = shlex.split(worst["refly"])
    assert any(w.startswith("navsd@") for w in words)  # the navigation noise goes along
    alone = tmp_path / "alone.parquet"
    code, _, err = run(capsys, *words[1:], "-o", str(alone), "--json")
    assert code == 0, err
    final = pq.read_table(alone).to_pandas().iloc[-1]
    row = guided[(guided["state"] == worst["state"]) & (guided["case"] == worst["case"])].iloc[0]
    assert final["time"] == row["flight_time_s"]
    assert final["ur"] == row["touchdown_north_mps"] and final["wr"] == row["touchdown_down_mps"]
    assert final["wprop"] == row["propellant_left_n"]


def report_median_us(run_dir: Path, guidance: str) -> float:
    report = json.loads((run_dir / "report.json").read_text())
    return float(report["guidance"][guidance]["guidance_us_per_cycle"]["median"])
