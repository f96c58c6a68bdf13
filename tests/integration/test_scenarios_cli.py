"""``mplcli scenarios`` end to end on 3 states: the table, report and plots; an
interrupted and resumed study equals an uninterrupted one; bad options exit 2 with nothing
written."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from mplcli.campaign.scenarios import run_study
from mplcli.cli import cli
from mplcli.handoff.states import load_states

ONLY = ["baseline", "hover"]  # the targeting deck and the chained pair: the quick ones
COLUMNS = {
    "scenario",
    "part",
    "state",
    "converged",
    "iterations",
    "flights",
    "miss_m",
    "ur",
    "vr",
    "wr",
    "propellant_used_n",
    "wall_s",
}


def _run(args: list[str]) -> object:
    return CliRunner().invoke(cli, args, catch_exceptions=False)


def test_scenarios_end_to_end_on_three_states(tmp_path: Path) -> None:
    out = tmp_path / "study"
    args = ["scenarios", "-n", "3", "--seed", "5", "--workers", "1", "--quiet", "-o", str(out)]
    result = _run(args + [a for s in ONLY for a in ("--only", s)])
    assert result.exit_code == 0, result.output
    table = pd.read_parquet(out / "scenarios.parquet")
    assert COLUMNS <= set(table.columns)
    assert list(table["part"]) == ["baseline"] * 3 + ["hover1", "hover2"] * 3
    assert list(table["state"]) == [0, 1, 2, 0, 0, 1, 1, 2, 2]
    base = table[table["part"] == "baseline"]
    ok = base[base["converged"]]
    assert len(ok) >= 1  # the baseline targets from its default guesses
    assert ok["wr"].between(1.95, 2.05).all() and ok["ur"].between(0.09, 2.11).all()
    assert (ok["propellant_used_n"] > 0).all() and (ok["flights"] > 0).all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["states"] == 3 and set(summary["parts"]) == {"baseline", "hover1", "hover2"}
    assert summary["parts"]["hover2"]["seed"]["converged"].startswith("180")
    report = (out / "report.txt").read_text()
    assert "baseline" in report and "180 of 234" in report
    # converged, and converged within the seed's 100 m, counted from the table
    within = summary["within"]["hover2"]
    ran = table[(table["part"] == "hover2") & (table["outcome"] != "not run")]
    assert within["states"] == len(ran) and within["converged"] == int(ran["converged"].sum())
    close = ran["converged"] & (ran["miss_m"] <= 100.0)
    assert within["within"] == int(close.sum())
    assert f"{within['within']}/{within['states']} within 100 m" in report
    assert (out / "baseline_ellipse.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "baseline_propellant.png").is_file()
    # a second run resumes everything: nothing is flown again
    again = _run(args + [a for s in ONLY for a in ("--only", s)])
    assert again.exit_code == 0 and "(0 now)" in again.output


def test_interrupted_and_resumed_equals_uninterrupted(tmp_path: Path) -> None:
    states, label = load_states(None)
    whole = run_study(tmp_path / "whole", states, label, ["baseline"], 3, 1, progress=False)

    class Stop(Exception):
        pass

    def stop(_task: object) -> None:
        raise Stop

    with pytest.raises(Stop):
        run_study(tmp_path / "cut", states, label, ["baseline"], 3, 1, progress=False, on_done=stop)
    partial = pd.read_parquet(tmp_path / "cut" / "scenarios.parquet")
    assert len(partial) == 1
    manifest = json.loads((tmp_path / "cut" / "manifest.json").read_text())
    assert manifest["status"] == "incomplete"
    resumed = run_study(tmp_path / "cut", states, label, ["baseline"], 3, 1, progress=False)
    assert resumed.done_before == 1 and resumed.done_now == 2
    drop = ["wall_s"]
    pd.testing.assert_frame_equal(whole.table.drop(columns=drop), resumed.table.drop(columns=drop))
    # another sample is refused, not mixed in
    with pytest.raises(Exception, match=r"other options \(.*--seed"):
        run_study(tmp_path / "cut", states, label, ["baseline"], 3, 2, progress=False)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["-n", "0"], "-n must be >= 1"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--only", "nope"], "--only 'nope'"),
        (["--pso", "-1"], "--pso must be >= 0"),
        (["--seed", "-3"], "--seed must be >= 0"),
        (["--states", "missing.parquet"], "states file not found"),
    ],
)
def test_bad_options_exit_2_and_write_nothing(
    tmp_path: Path, extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from mplcli.cli import main

    out = tmp_path / "study"
    with pytest.raises(SystemExit) as exc:
        main(["scenarios", "-o", str(out), "--quiet", *extra])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
