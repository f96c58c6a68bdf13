"""``mplcli closed-loop`` without flying: bad inputs give one clear error and write nothing;
the case numbering; the report's figures from rows; a directory of other inputs refused
naming the option that differs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mplcli.errors import MplcliError
from mplcli.mission import closedloop as C
from tests.fixtures.cli import run


@pytest.fixture
def states_file(tmp_path: Path) -> Path:
    from mplcli.handoff.states import load_states

    table, _ = load_states(None)
    path = tmp_path / "states.parquet"
    table.iloc[:2].to_parquet(path)
    return path


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["missing.parquet"], "STATES missing.parquet: no such file"),
        (["{states}", "--cases-per-state", "0"], "--cases-per-state must be >= 1, got 0"),
        (["{states}", "--guidance", "psychic"], "--guidance 'psychic': expected one of open"),
        (["{states}", "--rate", "0"], "--rate must be > 0, got 0"),
        (["{states}", "--seed", "-1"], "--seed must be >= 0, got -1"),
        (["{states}", "--controls", "nowhere"], "--controls nowhere: no such campaign"),
        (["{states}", "--dispersions", "nowhere.toml"], "--dispersions nowhere.toml: no such"),
        (["{states}", "--dispersions", "{states}"], "expected a TOML text file"),
        (["{states}", "--firewire", "5"], "--firewire is for --guidance replan"),
        (["{states}", "--guidance", "replan", "--firewire", "-1"], "--firewire must be >= 0"),
    ],
)
def test_a_bad_input_gives_one_clear_error_and_writes_nothing(
    capsys, tmp_path: Path, states_file: Path, args: list[str], expected: str
) -> None:
    out = tmp_path / "runs" / "x"
    argv = [a.replace("{states}", str(states_file)) for a in args]
    code, stdout, err = run(capsys, "closed-loop", *argv, "-o", str(out), "--quiet")
    assert code == 2
    assert stdout == ""
    assert expected in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def test_a_states_file_that_is_not_a_states_table_is_refused_before_anything_is_written(
    capsys, tmp_path: Path
) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    out = tmp_path / "out"
    code, _, err = run(capsys, "closed-loop", str(bad), "-o", str(out), "--quiet")
    assert code == 2 and str(bad) in err
    assert not out.exists()


def test_case_numbers_do_not_depend_on_how_many_cases_a_run_has() -> None:
    assert C.case_index(0, 0) == 0
    assert C.case_index(3, 5) == 3 * C.CASE_STRIDE + 5
    indices = {C.case_index(s, c) for s in range(20) for c in range(50)}
    assert len(indices) == 1000  # no two (state, case) share descent case
    with pytest.raises(MplcliError, match="at most"):
        C.case_index(1, C.CASE_STRIDE)


def _rows(miss: list[float], speed: list[float], prop: list[float]) -> pd.DataFrame:
    n = len(miss)
    return pd.DataFrame({
        "guidance": ["open"] * n, "state": np.arange(n) // 2, "case": np.arange(n) % 2,
        "status": ["ok"] * n, "miss_m": miss, "touchdown_speed_mps": speed,
        "propellant_used_n": prop, "propellant_left_n": [372.0 - p for p in prop],
        "max_tilt_deg": [np.nan] * n, "max_q_pa": [100.0] * n, "max_bank_deg": [10.0] * n,
        "guidance_cycles": [0] * n,
    })  # fmt: skip


def test_the_summary_counts_the_cases_within_each_level() -> None:
    rows = _rows([0.5, 5.0, 50.0, 500.0, 10.0], [0.5, 1.0, 2.0, 3.0, 1.5],
                 [100.0, 200.0, 300.0, 150.0, 250.0])  # fmt: skip
    s = C.summarize(rows)
    assert s["cases"] == 5 and s["states"] == 3
    assert s["percent_within_100m"] == 80.0  # 500 m is out
    assert s["percent_within_10m"] == 60.0  # 10 m itself is in
    assert s["percent_at_most_1mps"] == 40.0
    assert s["percent_within_10m_and_1mps"] == 40.0
    assert s["miss_m"]["median"] == 10.0 and s["miss_m"]["max"] == 500.0
    assert s["propellant_used_n"]["mean"] == 200.0
    assert s["propellant_left_min_n"] == 72.0
    assert s["max_tilt_deg"] is None  # never lit: no tilt


def test_the_worst_cases_are_the_largest_misses_ties_by_state_and_case() -> None:
    rows = _rows([3.0, 9.0, 9.0, 1.0], [1.0] * 4, [0.0] * 4)
    worst = C.worst_cases(rows, 3)
    assert list(zip(worst["state"], worst["case"], strict=True)) == [(0, 1), (1, 0), (0, 0)]


def _spec(out: Path, seed: int = 0, rate: float | None = None, force: bool = False) -> C.RunSpec:
    ident = {"format": C.FORMAT, "states_sha256": "ab", "states_count": 2,
             "cases_per_state": 4, "seed": seed, "controls": "bundled",
             "controls_sha256": "cd", "dispersions_sha256": "ef"}  # fmt: skip
    gident = {"guidance": "replan", "rate_hz": rate, "params": {}, "trajectories": False}
    return C.RunSpec(out, ident, gident, "replan", False, force=force)


def _write(path: Path, identity: dict, kind: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"kind": kind, "identity": identity}))


def test_a_directory_of_other_inputs_is_refused_naming_the_option(tmp_path: Path) -> None:
    out = tmp_path / "run"
    first = _spec(out, seed=0, rate=10.0)
    _write(out / "manifest.json", dict(first.identity), C.KIND)
    _write(out / "guidance" / "replan" / "manifest.json", dict(first.guidance_identity),
           f"{C.KIND} guidance")  # fmt: skip
    C.check_resume(first)  # the same run resumes
    with pytest.raises(MplcliError, match="--seed 0 there, 5 here"):
        C.check_resume(_spec(out, seed=5, rate=10.0))
    with pytest.raises(MplcliError, match=r"--rate 10.0 there, 2.0 here"):
        C.check_resume(_spec(out, seed=0, rate=2.0))
    C.check_resume(_spec(out, seed=5, rate=2.0, force=True))


def test_a_directory_that_is_not_a_closed_loop_run_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    _write(out / "manifest.json", {"seed": 0}, "mplcli optimize campaign")
    with pytest.raises(MplcliError, match="something else than a closed-loop run"):
        C.check_resume(_spec(out))
    other = tmp_path / "full"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(MplcliError, match="not a closed-loop run directory"):
        C.check_resume(_spec(other))


def test_every_guidance_law_has_a_description_and_open_is_one() -> None:
    laws = C.guidance_laws()
    assert "open" in laws
    assert all(isinstance(v, str) and v for v in laws.values())


def test_a_comparison_of_other_cases_is_refused_naming_what_differs(tmp_path: Path) -> None:
    from mplcli.commands.closed_loop import check_compare

    spec = _spec(tmp_path / "mine")
    other = tmp_path / "other"
    theirs = dict(spec.identity, seed=9, controls="runs/campaign", controls_sha256="zz")
    _write(other / "manifest.json", theirs, C.KIND)
    (other / "results.parquet").write_bytes(b"")
    with pytest.raises(MplcliError, match=r"flew other cases \(--seed differ"):
        check_compare(other, dict(spec.identity))
    _write(other / "manifest.json", dict(theirs, seed=0), C.KIND)
    check_compare(other, dict(spec.identity))  # other controls: a comparison
    _write(other / "manifest.json", dict(theirs, seed=0), "mplcli optimize campaign")
    with pytest.raises(MplcliError, match="not a closed-loop run directory"):
        check_compare(other, dict(spec.identity))
