"""``mplcli closed-loop --terrain ... --hazard-avoid`` on one state and one case over a
terrain with one crater whose wall is under the target: without avoidance the lander
touches down on the wall; with it, it diverts at the jettison to the nearest safe spot it
can reach and lands there. A flat terrain flies as no terrain does, and bad options are
refused before anything is written. ``mplcli terrain --hazards`` draws the map."""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from mplcli.environment.geodesy import distance_m
from mplcli.environment.terrain.hazard import HazardSettings, hazard_map
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.environment.terrain.synthetic import crater_profile
from mplcli.handoff.states import load_states
from mplcli.mission.controls import DEFAULT_TARGET
from mplcli.mission.dispersed import default_config_text
from tests.fixtures.cli import NoCapture, run

#: the crater's centre north of the target (m): the target is on its wall
CRATER_NORTH_M = 20.0
DIAMETER_M, DEPTH_M = 60.0, 12.0


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("hazards")
    axis = np.arange(-1200.0, 1200.0 + 1.0, 2.0)
    r = np.hypot(axis[:, None] - CRATER_NORTH_M, axis[None, :]) / (0.5 * DIAMETER_M)
    heights = 2500.0 + crater_profile(r, DEPTH_M, 0.2 * DEPTH_M)
    grid = root / "crater.npz"
    np.savez(grid, north_m=axis, east_m=axis, heights_m=heights,
             lat0_deg=DEFAULT_TARGET["latrefgd"], lon0_deg=DEFAULT_TARGET["lonref"])  # fmt: skip
    table, _ = load_states(None)
    states = root / "states.parquet"
    table.iloc[[0]].reset_index(drop=True).to_parquet(states)
    # the finer navigation of scripts/closedloop.sh: 1.67 m per horizontal axis
    text = default_config_text()
    assert "value = [13.3, 13.3, 0.0]" in text
    fine = root / "fine.toml"
    fine.write_text(text.replace("value = [13.3, 13.3, 0.0]", "value = [1.67, 1.67, 0.0]"))
    return {"root": root, "grid": grid, "states": states, "fine": fine}


def _fly(capsys, site: dict[str, Path], out: Path, *more: str) -> tuple[int, str, str]:
    return run(capsys, "closed-loop", str(site["states"]), "-o", str(out), "--cases-per-state",
               "1", "--seed", "7", "--guidance", "replan", "--firewire", "0", "--dispersions",
               str(site["fine"]), "--quiet", "--workers", "1", *more)  # fmt: skip


@pytest.fixture(scope="module")
def flown(site: dict[str, Path]) -> Path:
    out = site["root"] / "run"
    capsys = NoCapture()
    for more in ((), ("--hazard-avoid",)):
        code, _, err = _fly(capsys, site, out, "--terrain", f"grid {site['grid']}", *more)
        assert code == 0, err
    return out


def _map(site: dict[str, Path]):  # type: ignore[no-untyped-def]
    terrain = load_terrain(parse_terrain(f"grid {site['grid']}"))
    assert terrain is not None
    return hazard_map(terrain, HazardSettings(), centre=(DEFAULT_TARGET["latrefgd"],
                                                        DEFAULT_TARGET["lonref"]),
                      half_size_m=1000.0)  # fmt: skip


def test_without_avoidance_it_lands_on_the_crater_wall(site, flown: Path) -> None:
    rows = pd.read_parquet(flown / "results.parquet")
    plain = rows[rows["guidance"] == "replan"].iloc[0]
    assert plain["status"] == "ok"
    assert plain["on_hazard"] == 1.0
    assert math.isnan(plain["retarget_m"])
    assert plain["miss_m"] < 10.0  # it flew to the target: the target is the hazard
    hmap = _map(site)
    assert hmap.is_hazard(plain["touchdown_lat_deg"], plain["touchdown_lon_deg"])
    assert not hmap.is_safe(DEFAULT_TARGET["latrefgd"], DEFAULT_TARGET["lonref"])


def test_with_avoidance_it_lands_on_the_safe_spot_it_chose(site, flown: Path) -> None:
    rows = pd.read_parquet(flown / "results.parquet")
    avoid = rows[rows["guidance"] == "replan+avoid"].iloc[0]
    assert avoid["status"] == "ok"
    hmap = _map(site)
    # the chosen spot: moved off the wall, in the safe set, on the ground's height there
    assert avoid["retarget_m"] > 5.0
    assert hmap.is_safe(avoid["target_lat_deg"], avoid["target_lon_deg"])
    terrain = load_terrain(parse_terrain(f"grid {site['grid']}"))
    assert terrain is not None
    ground = terrain.height_above_spheroid_m(np.array(avoid["target_lat_deg"]),
                                             np.array(avoid["target_lon_deg"]))  # fmt: skip
    assert avoid["target_alt_m"] == pytest.approx(float(ground))
    # it lands within 10 m of that spot, on safe ground, softly
    assert avoid["on_hazard"] == 0.0
    assert not hmap.is_hazard(avoid["touchdown_lat_deg"], avoid["touchdown_lon_deg"])
    assert avoid["miss_m"] <= 10.0
    assert avoid["touchdown_speed_mps"] <= 1.0
    horizontal = distance_m(np.array(avoid["touchdown_lat_deg"]),
                            np.array(avoid["touchdown_lon_deg"]), np.array(avoid["target_alt_m"]),
                            np.array(avoid["target_lat_deg"]), np.array(avoid["target_lon_deg"]),
                            np.array(avoid["target_alt_m"]))  # fmt: skip
    assert float(horizontal) == pytest.approx(avoid["horizontal_miss_m"], rel=1e-9)
    report = json.loads((flown / "report.json").read_text())
    hz = report["guidance"]["replan+avoid"]["hazards"]
    assert hz["percent_on_safe_ground"] == 100.0 and hz["percent_retargeted"] == 100.0
    assert report["guidance"]["replan"]["hazards"]["percent_on_safe_ground"] == 0.0


def test_a_retargeted_case_re_flown_alone_lands_where_the_batch_put_it(
    capsys, tmp_path: Path, flown: Path
) -> None:
    report = json.loads((flown / "report.json").read_text())
    worst = report["worst"]["replan+avoid"][0]
    words = shlex.split(worst["refly"])
    assert any(w.startswith("gpar(15)@250=") for w in words)  # the aim offset goes along
    alone = tmp_path / "alone.parquet"
    code, _, err = run(capsys, *words[1:], "-o", str(alone), "--json")
    assert code == 0, err
    final = pq.read_table(alone).to_pandas().iloc[-1]
    rows = pd.read_parquet(flown / "results.parquet")
    row = rows[rows["guidance"] == "replan+avoid"].iloc[0]
    assert final["gdlat"] == row["touchdown_lat_deg"]
    assert final["long"] == row["touchdown_lon_deg"]
    assert final["wprop"] == row["propellant_left_n"]


def test_a_flat_terrain_flies_as_no_terrain(capsys, site, tmp_path: Path) -> None:
    code, _, err = _fly(capsys, site, tmp_path / "none", "--no-plots")
    assert code == 0, err
    code, _, err = _fly(capsys, site, tmp_path / "flat", "--no-plots", "--terrain", "flat")
    assert code == 0, err
    none = pd.read_parquet(tmp_path / "none" / "results.parquet")
    flat = pd.read_parquet(tmp_path / "flat" / "results.parquet")
    assert "on_hazard" not in none
    assert (flat["on_hazard"] == 0.0).all()
    same = [c for c in none.columns if c != "guidance_us_per_cycle"]
    pd.testing.assert_frame_equal(flat[same], none[same])


@pytest.mark.parametrize(("more", "message"), [
    (("--hazard-avoid",), "--hazard-avoid needs --terrain"),
    (("--terrain-per-state",), "--terrain-per-state needs --terrain"),
    (("--terrain", "flat", "--terrain-per-state"), "--terrain-per-state needs a synthetic"),
    (("--terrain", "moon seed=1"), "--terrain 'moon seed=1': unknown terrain kind"),
    (("--terrain", "flat", "--hazard-margin", "-1"), "--hazard-margin must be >= 0"),
    (("--terrain", "flat", "--slope-limit", "95"), "--slope-limit must be < 90"),
])  # fmt: skip
def test_bad_terrain_options_are_refused_before_anything_is_written(
    capsys, site, tmp_path: Path, more: tuple[str, ...], message: str
) -> None:
    out = tmp_path / "never"
    code, stdout, err = _fly(capsys, site, out, *more)
    assert code == 2 and stdout == ""
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_avoidance_needs_a_powered_law(capsys, site, tmp_path: Path) -> None:
    code, _, err = run(capsys, "closed-loop", str(site["states"]), "-o", str(tmp_path / "x"),
                       "--guidance", "open", "--terrain", "flat", "--hazard-avoid")  # fmt: skip
    assert code == 2 and "needs a guidance with the powered law" in err


def test_the_terrain_command_draws_the_hazard_map(capsys, site, flown: Path,
                                                 tmp_path: Path) -> None:  # fmt: skip
    deck = flown / "guidance" / "replan" / "decks" / "state_0000.inp"
    out = tmp_path / "terrain"
    code, stdout, err = run(capsys, "terrain", str(deck), "--hazards", "-o", str(out))
    assert code == 0, err
    assert (out / "hazards.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "hazards.json").read_text())
    assert summary["target_safe"] is False
    assert summary["footprint"]["tgo_s"] > 0.0
    assert summary["chosen"]["moved_m"] > 5.0
    assert "hazard map:" in stdout


def test_retargeted_runs_give_the_same_rows_on_one_worker_or_two(
    capsys, site, tmp_path: Path
) -> None:
    table, _ = load_states(None)
    states = tmp_path / "two.parquet"
    table.iloc[[3, 11]].reset_index(drop=True).to_parquet(states)
    terrain = ("synthetic seed=5 size_m=3000 spacing_m=2 crater_min_diameter_m=10 "
               "crater_max_diameter_m=500 crater_density_km2=0.06")  # fmt: skip
    frames = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        code, _, err = run(capsys, "closed-loop", str(states), "-o", str(out),
                           "--cases-per-state", "1", "--seed", "3", "--guidance", "replan",
                           "--firewire", "0", "--dispersions", str(site["fine"]), "--terrain",
                           terrain, "--terrain-per-state", "--hazard-avoid", "--quiet",
                           "--no-plots", "--workers", workers)  # fmt: skip
        assert code == 0, err
        frames.append(pd.read_parquet(out / "results.parquet").drop(
            columns=["guidance_us_per_cycle"]))  # fmt: skip
    pd.testing.assert_frame_equal(frames[0], frames[1])
    manifest = json.loads((tmp_path / "w1" / "manifest.json").read_text())
    assert manifest["identity"]["terrain"] == terrain
    assert manifest["identity"]["terrain_per_state"] is True
    assert manifest["identity"]["hazards"]["margin_m"] == 5.0
    sub = json.loads((tmp_path / "w1" / "guidance" / "replan+avoid" / "manifest.json").read_text())
    assert sub["identity"]["hazard_avoid"] is True
    # another margin is refused, naming the hazard settings
    code, _, err = run(capsys, "closed-loop", str(states), "-o", str(tmp_path / "w1"),
                       "--cases-per-state", "1", "--seed", "3", "--guidance", "replan",
                       "--firewire", "0", "--dispersions", str(site["fine"]), "--terrain",
                       terrain, "--terrain-per-state", "--hazard-margin", "6", "--quiet",
                       "--no-plots")  # fmt: skip
    assert code == 2 and "hazard settings" in err
