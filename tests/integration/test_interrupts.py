"""Ctrl-C and SIGTERM of the resumable batch runs: exit 130 with one line that says what was
saved and how to resume (also when Ctrl-C lands inside numba-compiled code); a rerun resumes
to the rows an uninterrupted run gives; reach's progress moves inside a state."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from mplcli.campaign import reach as reach_mod
from mplcli.campaign.config import load_config
from mplcli.campaign.continuation import ContinuationSpec
from mplcli.campaign.continuation import run as run_continuation
from mplcli.campaign.problem import StateOutcome
from mplcli.campaign.reach import ReachOptions, run_reach
from mplcli.campaign.runner import RunSpec, run_campaign
from mplcli.errors import Interrupted
from mplcli.handoff.frames import velocity_components

NOMINAL = {
    "gdalt": 13247.23925, "azvelr": 102.79617, "gammar": -21.07023,
    "gdlat": -15.812887, "long": 93.666346, "velr": 501.01721,
}  # fmt: skip
#: a state takes about a second and a half: a signal sent just after the first state is
#: saved lands in the second
SLOW = ["--particles", "6", "--epochs", "100", "--seed", "3", "--quiet"]
TINY = {"pso": {"particles": 6, "epochs": 3}}
RESUME = "; run the same command again to resume"


def _states(n: int) -> pd.DataFrame:
    rows = []
    for k in range(n):
        s = dict(NOMINAL, gdalt=NOMINAL["gdalt"] - 400.0 * k, gdlat=NOMINAL["gdlat"] - 0.01 * k,
                 long=NOMINAL["long"] + 0.02 * k)  # fmt: skip
        u, v, w = velocity_components(s["velr"], s["azvelr"], s["gammar"])
        s.update(ur=float(u), vr=float(v), wr=float(w))
        rows.append(s)
    df = pd.DataFrame(rows)
    df["source_index"] = np.arange(n, dtype=np.int64) + 100
    return df


@pytest.fixture(scope="module")
def states_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("states") / "four.parquet"
    _states(4).to_parquet(path, index=False)
    return path


def _children(pid: int) -> list[int]:
    """The pool workers of process ``pid`` (its spawned children), from /proc."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(stat[stat.rfind(")") + 2 :].split()[1]) == pid and b"spawn_main" in cmdline:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2 :].split()[0] not in ("Z", "X")  # a zombie has ended


@contextmanager
def _optimize(states: Path, out: Path, *extra: str, group: bool = False) -> Iterator[Any]:
    """``mplcli optimize`` in a subprocess (Ctrl-C armed even under a shell that ignores
    it; ``group``: in its own process group, as a terminal's foreground job)."""
    cmd = [sys.executable, "-m", "mplcli", "optimize", str(states), "-o", str(out), *SLOW,
           *extra]  # fmt: skip

    def arm() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group, preexec_fn=arm)  # fmt: skip
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _wait_for_first_state(out: Path, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + 240
    while not (out / "parts" / "state_000").is_dir():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no state finished"
        time.sleep(0.05)
    time.sleep(0.3)  # into the next state's engine batches


def _saved(out: Path) -> int:
    return len([p for p in (out / "parts").iterdir() if p.name.startswith("state_")])


def _assert_interrupted(proc: subprocess.Popen[str], out: Path, total: int) -> int:
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    k = _saved(out)
    assert 1 <= k < total
    # one line, no traceback (numba's SystemError nor a worker's KeyboardInterrupt)
    assert stderr.strip() == f"interrupted: {k} of {total} states saved in {out}{RESUME}"
    assert stdout == ""
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "incomplete" and manifest["states_done"] == k
    assert len(pd.read_parquet(out / "results.parquet")) == k  # collated on the way out
    return k


def _reference(tmp_path: Path, states: Path, limit: int) -> pd.DataFrame:
    config = load_config(overrides={"pso": {"particles": 6, "epochs": 100}})
    spec = RunSpec(tmp_path / "reference", config, seed=3)
    table = pd.read_parquet(states).iloc[:limit].reset_index(drop=True)
    return run_campaign(spec, table, "reference", progress=False).results


def test_ctrl_c_with_one_worker_exits_130_and_the_rerun_resumes(
    tmp_path: Path, states_file: Path
) -> None:
    out = tmp_path / "run"
    args = ("--workers", "1", "--limit", "2")
    with _optimize(states_file, out, *args) as proc:
        _wait_for_first_state(out, proc)
        proc.send_signal(signal.SIGINT)  # lands in numba-compiled code almost surely
        saved = _assert_interrupted(proc, out, 2)
    with _optimize(states_file, out, *args, "--json") as again:
        stdout, stderr = again.communicate(timeout=240)
    assert again.returncode == 0, stderr
    done = json.loads(stdout)
    assert (done["done_before"], done["done_now"], done["complete"]) == (saved, 2 - saved, True)
    pd.testing.assert_frame_equal(
        pd.read_parquet(out / "results.parquet").drop(columns="seconds"),
        _reference(tmp_path, states_file, 2).drop(columns="seconds"),
    )


def test_ctrl_c_of_the_foreground_group_with_workers_stops_them(
    tmp_path: Path, states_file: Path
) -> None:
    out = tmp_path / "run"
    with _optimize(states_file, out, "--workers", "2", group=True) as proc:
        _wait_for_first_state(out, proc)
        workers = _children(proc.pid)
        assert len(workers) == 2
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: every process
        _assert_interrupted(proc, out, 4)
    assert not [w for w in workers if _alive(w)]


def test_sigterm_exits_130_with_the_same_message(tmp_path: Path, states_file: Path) -> None:
    out = tmp_path / "run"
    with _optimize(states_file, out, "--workers", "1", "--limit", "2") as proc:
        _wait_for_first_state(out, proc)
        proc.send_signal(signal.SIGTERM)
        assert _assert_interrupted(proc, out, 2) == 1


def test_an_interrupted_continuation_says_what_was_saved(tmp_path: Path) -> None:
    spec = ContinuationSpec(tmp_path / "c", load_config(overrides=TINY), seed=2)

    def stop(outcome: StateOutcome) -> None:
        raise KeyboardInterrupt

    with pytest.raises(Interrupted) as info:
        run_continuation(spec, _states(3), "three", progress=False, on_state_done=stop)
    assert str(info.value) == f"interrupted: 1 of 3 states saved in {tmp_path / 'c'}{RESUME}"
    resumed = run_continuation(spec, _states(3), "three", progress=False)
    assert (resumed.done_before, resumed.done_now) == (1, 2)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three states at a budget that lands none of them (the PSO alone, no polish): reach
    searches all three."""
    out = tmp_path_factory.mktemp("campaign") / "run"
    pso_only = load_config(overrides={**TINY, "polish": {"enabled": False}})
    run_campaign(RunSpec(out, pso_only, seed=5), _states(3), "three", progress=False)
    return out


REACH = ReachOptions(particles=4, epochs=3, seeds=2)


def _copy(campaign: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(campaign, to)
    return to


def _rows(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns="seconds").reset_index(drop=True)


@pytest.fixture(scope="module")
def reach_reference(campaign: Path, tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    run = _copy(campaign, tmp_path_factory.mktemp("reach") / "run")
    return run_reach(run, REACH, seed=1, workers=1, progress=False)


def test_an_interrupted_reach_says_what_was_saved_and_resumes(
    campaign: Path, reach_reference: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = _copy(campaign, tmp_path / "run")
    calls: list[int] = []
    search = reach_mod.search_state

    def second_is_interrupted(task: reach_mod.ReachTask) -> reach_mod.ReachOutcome:
        calls.append(task.state_id)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return search(task)

    monkeypatch.setattr(reach_mod, "search_state", second_is_interrupted)
    with pytest.raises(Interrupted) as info:
        run_reach(run, REACH, seed=1, workers=1, progress=False)
    assert str(info.value) == f"interrupted: 1 of 3 states saved in {run / 'reach'}{RESUME}"
    assert len(pd.read_parquet(run / "reach.parquet")) == 1
    monkeypatch.setattr(reach_mod, "search_state", search)
    resumed = run_reach(run, REACH, seed=1, workers=1, progress=False)
    pd.testing.assert_frame_equal(_rows(resumed), _rows(reach_reference))


def test_reach_rows_do_not_depend_on_the_workers(
    campaign: Path, reach_reference: pd.DataFrame, tmp_path: Path
) -> None:
    run = _copy(campaign, tmp_path / "run")
    pooled = run_reach(run, REACH, seed=1, workers=2, progress=False)
    pd.testing.assert_frame_equal(_rows(pooled), _rows(reach_reference))


class _Recorder:
    """A stand-in for the progress bar: every count it was moved to."""

    def __init__(self, total: int, initial: int) -> None:
        self.total, self.n, self.counts = total, initial, [initial]
        self.postfixes: list[str] = []

    def update(self, n: int = 1, postfix: str | None = None) -> None:
        self.advance_to(self.n + n, postfix)

    def advance_to(self, n: int, postfix: str | None = None) -> None:
        self.n = n
        self.counts.append(n)
        self.postfixes.append(postfix or "")


def test_reach_progress_moves_inside_a_state(
    campaign: Path, reach_reference: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bars: list[_Recorder] = []

    @contextmanager
    def recording(total: int, *args: object, initial: int = 0, **kwargs: object) -> Iterator[Any]:
        bars.append(_Recorder(total, initial))
        yield bars[-1]

    monkeypatch.setattr(reach_mod, "progress_bar", recording)
    monkeypatch.setattr(reach_mod, "PROGRESS_EVERY_S", 0.0)  # report every epoch
    run = _copy(campaign, tmp_path / "run")
    table = run_reach(run, REACH, seed=1, workers=1, progress=False)
    pd.testing.assert_frame_equal(_rows(table), _rows(reach_reference))  # reporting changes nothing
    (bar,) = bars
    budget = REACH.seeds * REACH.epochs
    assert bar.total == 3 * budget and bar.counts[-1] == bar.total
    assert bar.counts == sorted(bar.counts)  # never backwards
    inside = [c for c in bar.counts if c % budget]
    assert len(set(inside)) >= 3 * (budget - 2)  # nearly every epoch of every state shows
    assert any("seed 2/2" in p for p in bar.postfixes)
    assert bar.postfixes[-1].startswith("3/3 states; state 2: ")
