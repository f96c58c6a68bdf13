"""The topography sensor recorded along flown trajectories, and ``mplcli terrain``: the true
height above the ground is the engine's ``hagl``, a table's trajectories read apart and
seeded each their own, and the command writes its files, or one error and nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mplcli.engine import Trajectory, fly
from mplcli.environment.terrain.sensor import RadarAltimeter
from mplcli.mission.altimetry import SENSOR_COLUMNS, record_sensor
from mplcli.mission.controls import control_space, render_state_deck
from mplcli.mission.program import mpl_program
from tests.fixtures.cli import run

NOMINAL = {
    "gdalt": 13247.23925, "azvelr": 102.79617, "gammar": -21.07023,
    "gdlat": -15.812887, "long": 93.666346, "velr": 501.01721,
}  # fmt: skip
SITE = "synthetic seed=3"


@pytest.fixture(scope="module")
def flown() -> Trajectory:
    """The MPL deck of the nominal state flown over the synthetic site."""
    return fly(mpl_program(NOMINAL, terrain=SITE))


def _table(n: int) -> pd.DataFrame:
    """``n`` straight descents near the MPL target, as a campaign's trajectories table."""
    parts = []
    for s in range(n):
        t = np.linspace(0.0, 60.0, 121)
        parts.append(pd.DataFrame({
            "state_id": np.int64(10 + s), "time": t, "gdlat": -15.83 - 0.0003 * t - 0.005 * s,
            "long": 93.79 + 0.0004 * t, "gdalt": 2600.0 + 3000.0 * (1.0 - t / 60.0),
        }))  # fmt: skip
    return pd.concat(parts, ignore_index=True)


def test_the_true_height_along_a_flown_mpl_deck_is_the_engines_hagl(flown: Trajectory) -> None:
    assert flown.status == "ok"
    table = record_sensor(flown, SITE, RadarAltimeter(rate_hz=None))
    np.testing.assert_allclose(table["hagl_m"], flown.columns["hagl"], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(table["time"], flown.columns["time"])
    assert list(table.columns) == list(SENSOR_COLUMNS)
    assert abs(table["distance_to_go_m"].iloc[-1]) < 1e-9
    # on the sensor's clock: 20 readings a second from handoff to touchdown
    clocked = record_sensor(flown, SITE)
    assert len(clocked) == int(flown.columns["time"][-1] * 20 + 1e-9) + 1
    assert set(clocked["status"]) <= {"ok", "dropout", "above_max_range", "below_min_range"}
    ok = clocked["status"] == "ok"
    error = clocked["measured_m"][ok] / clocked["true_range_m"][ok] - 1.0
    assert 0.007 < error.std() < 0.013  # the 1 % noise
    deviation = clocked["ground_m"] - clocked.attrs["mean_surface_m"]
    np.testing.assert_allclose(clocked["deviation_m"], deviation)


def test_a_tables_trajectories_are_read_apart_each_with_its_own_stream() -> None:
    table = _table(3)
    out = record_sensor(table, SITE, RadarAltimeter(rate_hz=None), seed=4, limit=2)
    assert list(out.columns) == ["state_id", *SENSOR_COLUMNS]
    assert list(out.groupby("trajectory")["state_id"].first()) == [10, 11]
    again = record_sensor(table, SITE, RadarAltimeter(rate_hz=None), seed=4, limit=2)
    pd.testing.assert_frame_equal(out, again)
    a = out[out["trajectory"] == 0]["measured_m"].to_numpy()
    b = out[out["trajectory"] == 1]["measured_m"].to_numpy()
    assert not np.allclose(a, b, equal_nan=True)


def test_mplcli_terrain_writes_the_sensor_table_and_the_plots(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "trajectories.parquet"
    _table(4).to_parquet(source)
    out = tmp_path / "runs" / "sensor"
    code, stdout, err = run(capsys, "terrain", str(source), "--terrain", SITE, "-n", "2",
                            "--seed", "7", "-o", str(out), "--json")  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)
    assert [t["state_id"] for t in summary["trajectories"]] == [10, 11]
    assert summary["terrain"] == SITE and summary["altimeter"]["noise_fraction"] == 0.01
    for name in ("sensor.parquet", "summary.json", "deviation.png", "altimeter.png", "map.png"):
        assert (out / name).stat().st_size > 0, name
    table = pd.read_parquet(out / "sensor.parquet")
    assert table["trajectory"].nunique() == 2 and set(SENSOR_COLUMNS) <= set(table.columns)
    assert json.loads((out / "summary.json").read_text()) == summary


def test_mplcli_terrain_flies_a_deck_over_its_terrain(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flown: Trajectory
) -> None:
    lower, upper = control_space().arrays()
    deck = tmp_path / "state.inp"
    render_state_deck(NOMINAL, (lower + upper) / 2.0, deck, terrain=SITE)
    out = tmp_path / "deck_run"
    code, stdout, err = run(capsys, "terrain", str(deck), "-o", str(out), "--rate", "0",
                            "--no-plots")  # fmt: skip
    assert code == 0, err
    assert "terrain 'synthetic seed=3'" in stdout
    assert sorted(p.name for p in out.iterdir()) == ["sensor.parquet", "summary.json"]
    table = pd.read_parquet(out / "sensor.parquet")
    assert abs(table["hagl_m"].iloc[-1]) < 1e-6  # the touchdown, on the local ground


@pytest.mark.parametrize(
    ("args", "message"),
    [(["missing.parquet", "--terrain", SITE], "no such deck, trajectories table or run"),
     (["TABLE", "--terrain", "bumpy seed=3"], "--terrain 'bumpy seed=3': unknown terrain kind"),
     (["TABLE", "--terrain", "grid nowhere.npz"], "does not exist"),
     (["TABLE"], "give --terrain SPEC"),
     (["TABLE", "--terrain", SITE, "--dropout", "2"], "--dropout must be in [0, 1]")],
)  # fmt: skip
def test_mplcli_terrain_bad_input_is_one_error_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    table = tmp_path / "t.parquet"
    _table(1).to_parquet(table)
    args = [str(table) if a == "TABLE" else str(tmp_path / a) if a.endswith(".parquet") else a
            for a in args]  # fmt: skip
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "terrain", *args, "-o", str(out))
    assert code == 2 and stdout == ""
    assert message in err and err.count("\n") == 1 and err.startswith("error: ")
    assert not out.exists()
