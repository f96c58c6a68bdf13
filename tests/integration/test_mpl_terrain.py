"""The MPL deck on terrain (``[flight] terrain``): the jettison 1000 m above the local ground,
the touchdown on it, the engine's impact on it and the cost's heights above it.

Without a terrain, and over the flat ground at the datum (``'flat'``, ``'flat level=2500'``),
the MPL program and a campaign fly bit for bit as before; over a synthetic site the events
land on their heights above the ground; ``mplcli run`` flies a rendered state deck that
names a terrain; a bad ``[flight] terrain`` is one error naming the file and key.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mplcli.campaign.config import load_config
from mplcli.campaign.problem import StateTask, SwarmCost, solve_state, state_program
from mplcli.campaign.runner import RunSpec, run_campaign
from mplcli.cli import cli
from mplcli.engine import BatchResult, FlightProgram, run_kernel
from mplcli.engine import layout as L
from mplcli.engine.integrator import MISC_NAMES
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.errors import MplcliError
from mplcli.handoff.frames import velocity_components
from mplcli.mission.controls import control_space, render_state_deck, render_state_text
from mplcli.mission.cost import CostConfig, evaluate, terrain_miss_m
from mplcli.mission.program import apply_controls, landing_target, mpl_program

NOMINAL = {
    "gdalt": 13247.23925, "azvelr": 102.79617, "gammar": -21.07023,
    "gdlat": -15.812887, "long": 93.666346, "velr": 501.01721,
}  # fmt: skip
SITE = "synthetic seed=3"
TINY = {"pso": {"particles": 6, "epochs": 3}}
_KEEP = [i for i, name in enumerate(MISC_NAMES) if name != "guidance_seconds"]
_COLS = ("time", "event", "gdalt", "gdlat", "long", "ur", "vr", "wr", "wprop", "thrust", "eta",
         "bnkang", "hagl")  # fmt: skip


def _controls(n: int, seed: int) -> np.ndarray:
    lower, upper = control_space().arrays()
    return np.random.default_rng(seed).uniform(lower, upper, (n, len(lower)))


def _states(n: int) -> np.ndarray:
    base = np.array([NOMINAL[k] for k in ("gdalt", "gdlat", "long", "velr", "azvelr", "gammar")])
    shift = np.array([[-900.0 * i, -0.01 * i, 0.02 * i, 3.0 * i, 0.5 * i, -0.2 * i]
                      for i in range(n)])  # fmt: skip
    return base + shift


Flown = tuple[FlightProgram, BatchResult]


def _flown(terrain: str | None, x: np.ndarray, states: np.ndarray) -> Flown:
    program = mpl_program(NOMINAL, terrain=terrain)
    return program, run_kernel(program, apply_controls(program, x, states), record=True)


def _arrays(batch: BatchResult) -> list[np.ndarray]:
    return [batch.records, batch.offsets, batch.final, batch.misc[:, _KEEP], batch.event_time,
            batch.event_state, batch.event_row, np.asarray(batch.guidance)]  # fmt: skip


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.fixture(scope="module")
def site_batch() -> Flown:
    """16 flights with random controls over the synthetic site."""
    x = np.repeat(_controls(8, 1), 2, axis=0)
    states = np.repeat(_states(2)[None, :, :], 8, axis=0).reshape(16, 6)
    return _flown(SITE, x, states)


# ------------------------------------------------------------------ the flat ground


def test_the_mpl_program_over_the_flat_datum_flies_bit_for_bit() -> None:
    x = np.repeat(_controls(6, 7), 3, axis=0)
    states = np.repeat(_states(3)[None, :, :], 6, axis=0).reshape(18, 6)
    _, base = _flown(None, x, states)
    assert {"ok", "impact"} <= set(base.status_names)  # touchdowns and crashes both
    for terrain in ("flat", "flat level=2500"):
        _, other = _flown(terrain, x, states)
        assert all(_same_bits(a, b) for a, b in zip(_arrays(base), _arrays(other), strict=True))
        for name, values in base.extrema.items():
            assert _same_bits(values, other.extrema[name]), (terrain, name)
    np.testing.assert_array_equal(base.extrema["min_hagl_m"], base.extrema["min_gdalt_m"] - 2500)


def test_a_flat_terrains_deck_writes_its_criteria_on_gdalt_at_its_level() -> None:
    x = _controls(1, 0)[0]
    plain = render_state_text(NOMINAL, x)
    flat = render_state_text(NOMINAL, x, terrain="flat")
    assert "terrain" not in plain and "  terrain = 'flat',\n" in flat
    for text in (plain, flat):
        assert "critr = 'gdalt',\n  value = 3500.0," in text
        assert "critr = 'gdalt',\n  value = 2500.0," in text
    low = render_state_text(NOMINAL, x, {"altref": 2400.0}, terrain="flat level=2400")
    assert "value = 3400.0," in low and "critr = 'hagl'" not in low


def _campaign(tmp_path: Path, name: str, flight: dict[str, object]) -> pd.DataFrame:
    rows = []
    for i, (dalt, dlat, dlon) in enumerate(((0.0, 0.0, 0.0), (-1500.0, -0.03, 0.05))):
        s = dict(NOMINAL, gdalt=NOMINAL["gdalt"] + dalt, gdlat=NOMINAL["gdlat"] + dlat,
                 long=NOMINAL["long"] + dlon)  # fmt: skip
        u, v, w = velocity_components(s["velr"], s["azvelr"], s["gammar"])
        rows.append(dict(s, ur=float(u), vr=float(v), wr=float(w), source_index=17 + i))
    config = load_config(overrides={**TINY, "flight": flight})
    run_campaign(RunSpec(tmp_path / name, config, seed=11), pd.DataFrame(rows), "two states",
                 progress=False)  # fmt: skip
    return pd.read_parquet(tmp_path / name / "results.parquet").drop(columns=["seconds"])


def test_a_campaign_over_the_flat_datum_gives_the_same_results(tmp_path: Path) -> None:
    base = _campaign(tmp_path, "plain", {})
    flat = _campaign(tmp_path, "flat", {"terrain": "flat"})
    assert len(base) == 2
    pd.testing.assert_frame_equal(base, flat, check_exact=True)


# ------------------------------------------------------------------ a synthetic site


def test_the_jettison_and_touchdown_land_on_their_heights_above_the_ground(
    site_batch: Flown,
) -> None:
    program, batch = site_batch
    site = load_terrain(parse_terrain(SITE))
    assert site is not None
    numbers = [e.number for e in program.events]
    jett, touch = numbers.index(250), numbers.index(499)
    landed = 0
    for i in range(len(batch)):
        rows = batch.records[batch.offsets[i] : batch.offsets[i + 1]]
        if batch.event_row[i, jett] >= 0:
            at = rows[batch.event_row[i, jett]]
            assert abs(at[L.O_HAGL] - 1000.0) < 1e-6
            ground = float(site.height_above_spheroid_m(at[L.O_GDLAT], at[L.O_LONG]))
            assert abs(at[L.O_GDALT] - 1000.0 - ground) < 1e-6  # not gdalt = 3500
            assert abs(at[L.O_GDALT] - 3500.0) > 1e-3
        if batch.status_names[i] == "ok" and batch.event_row[i, touch] >= 0:
            landed += 1
            end = batch.final[i]
            assert abs(end[L.O_HAGL]) < 1e-6
            ground = float(site.height_above_spheroid_m(end[L.O_GDLAT], end[L.O_LONG]))
            assert abs(end[L.O_GDALT] - ground) < 1e-6
        assert batch.extrema["min_hagl_m"][i] >= -1e-6  # never below the ground
    assert landed >= 2


def test_the_impact_stop_is_on_the_local_ground(site_batch: Flown) -> None:
    _, batch = site_batch
    crashed = [i for i, s in enumerate(batch.status_names) if s == "impact"]
    assert crashed
    for i in crashed:
        assert abs(batch.final[i, L.O_HAGL]) < 1e-6
        assert "hagl fell through 0" in batch.reason(i)


def test_the_cost_measures_the_altitude_miss_from_the_local_ground(site_batch: Flown) -> None:
    program, batch = site_batch
    target = landing_target(None, SITE)
    assert abs(target["altref"] - 2500.0) > 1e-3  # the site's ground at the target
    i = next(k for k, s in enumerate(batch.status_names) if s == "ok")
    rows = batch.records[batch.offsets[i] : batch.offsets[i + 1]]
    traj = {name: rows[:, L.OUTPUT_NAMES.index(name)].copy() for name in _COLS}
    extrema = {name: float(v[i]) for name, v in batch.extrema.items()}
    cfg = CostConfig(altitude_tol_m=0.1)
    landed = evaluate(traj, target, cfg, "ok", extrema, on_terrain=True)
    hagl = float(traj["hagl"][-1])
    assert landed.terms["end_alt"] == hagl**2 and not landed.below_surface
    assert landed.miss_distance_m == terrain_miss_m(traj["gdlat"][-1], traj["long"][-1], hagl,
                                                    target)  # fmt: skip
    # end 0.05 m above the local ground (far from gdalt - altref): the miss is 0.05 m high
    traj["hagl"][-1] += 0.05
    traj["gdalt"][-1] += 0.05
    above = evaluate(traj, target, cfg, "ok", extrema, on_terrain=True)
    assert math.isclose(above.terms["end_alt"], (hagl + 0.05) ** 2)
    assert abs(float(traj["gdalt"][-1]) - target["altref"]) > 0.5
    # a record 1 m below the local ground is below the surface
    traj["hagl"][len(rows) // 2] = -1.0
    assert evaluate(traj, target, cfg, "ok", None, on_terrain=True).below_surface


def test_a_state_solved_over_the_site_reports_heights_above_the_ground() -> None:
    budget = {"pso": {"particles": 6, "epochs": 2}, "polish": {"enabled": False}}
    config = load_config(overrides={**budget, "flight": {"terrain": SITE}})
    program = state_program(NOMINAL, config)
    assert program.value("altref") == landing_target(config.target, SITE)["altref"]
    cost = SwarmCost(program, config)
    assert cost.on_terrain and cost.target["altref"] == program.value("altref")
    out = solve_state(StateTask(0, 0, NOMINAL, 5, config))
    row, traj = out.row, out.trajectory
    assert "critr = 'hagl'" in out.deck_text and f"terrain = '{SITE}'" in out.deck_text
    assert row["altitude_miss_m"] == float(traj["hagl"].iloc[-1])
    names = ("miss_distance_m", "horizontal_miss_m", "altitude_miss_m")
    miss, horizontal, height = (float(row[k]) for k in names)  # type: ignore[arg-type]
    assert math.isclose(miss, math.hypot(horizontal, height))


# ------------------------------------------------------------------ the command line, config


def test_mplcli_run_flies_a_rendered_state_deck_over_a_grid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a tilted plane in north/east metres around the target, named relative to the cwd
    axis = np.linspace(-30000.0, 30000.0, 61)
    heights = 2450.0 + 0.02 * axis[:, None] - 0.015 * axis[None, :]
    monkeypatch.chdir(tmp_path)
    np.savez("plane.npz", north_m=axis, east_m=axis, heights_m=heights, lat0_deg=-15.8384,
             lon0_deg=93.8023)  # fmt: skip
    deck = tmp_path / "decks" / "state.inp"
    deck.parent.mkdir()
    render_state_deck(NOMINAL, _controls(1, 1)[0], deck, terrain="grid plane.npz")
    assert f"terrain = 'grid {tmp_path / 'plane.npz'}'" in deck.read_text()
    monkeypatch.chdir(deck.parent)
    result = CliRunner().invoke(cli, ["run", str(deck), "-o", "out.parquet"])
    assert result.exit_code == 0, result.output
    assert "status: ok" in result.output
    rows = pd.read_parquet(deck.parent / "out.parquet")
    assert abs(rows["hagl"].iloc[-1]) < 1e-6
    assert 250.0 in set(rows["event"]) and 499.0 in set(rows["event"])


def test_a_bad_flight_terrain_names_the_file_and_key(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('[flight]\nterrain = "bumpy seed=3"\n', encoding="utf-8")
    with pytest.raises(MplcliError) as err:
        load_config(path)
    text = str(err.value)
    assert str(path) in text and "[flight] terrain = 'bumpy seed=3'" in text
    assert "unknown terrain kind" in text and text.count("\n") == 0
    with pytest.raises(MplcliError, match=r"\[flight\] terrain must be a string"):
        load_config(overrides={"flight": {"terrain": 3}})


def test_the_default_flight_keeps_the_campaign_digest() -> None:
    plain = load_config()
    assert "flight" not in plain.to_dict()
    adaptive = load_config("adaptive")
    assert adaptive.to_dict()["flight"] == {"integrator": 4}
    assert (
        load_config(overrides={"flight": {"terrain": SITE}}).to_dict()["flight"]["terrain"] == SITE
    )
