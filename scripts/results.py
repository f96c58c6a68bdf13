#!/usr/bin/env python3
"""Regenerate the measured tables of docs/results.md from run directories and benchmarks.

    python scripts/results.py [--runs runs] [--write docs/results.md] [--bench [engine pso]]
                              [--campaign DIR] [--timing FILE]

Each generated table sits between ``<!-- BEGIN table:NAME -->`` and ``<!-- END table:NAME -->``
in docs/results.md; everything outside the markers is left alone. A table is rebuilt only
when its inputs exist, otherwise it is kept as it stands, so the script never deletes a
figure it cannot remake:

- ``timing``: the README's two commands timed on a fresh environment by
  ``scripts/timing.sh`` (RUNS/timing.json, or ``--timing``);
- ``engine``, ``pso``: only with ``--bench``: the printed output of ``python -m mplcli bench
  engine`` / ``bench pso``, with the date, machine and load average;
- ``campaign``: ``python -m mplcli report DIR --json`` and DIR/results.parquet (DIR: the
  ``FULL=1 scripts/campaign.sh`` campaign, RUNS/full/campaign, or ``--campaign``);
- ``reach``: DIR/reach.parquet (``mplcli reach DIR``);
- ``closed-loop``: every ``mplcli closed-loop`` directory RUNS/cl/NAME (report.json,
  manifest.json), a row per guidance flown there;
- ``hazards``: every ``mplcli closed-loop --terrain`` directory RUNS/hz/NAME
  (``scripts/hazards.sh``: results.parquet, manifest.json, coverage.json), a row per
  guidance;
- ``scenarios``: the ``mplcli scenarios`` study RUNS/scenarios (``scripts/scenarios.sh``;
  its PSO comparison from RUNS/scenarios-pso), finished or as far as it went;
- ``whole-set``: every ``mplcli optimize`` campaign RUNS/c2001/NAME over the bundled Monte
  Carlo set or a sample of it (``scripts/wholeset.sh``), a row each;
- ``generators``: every ``mplcli evaluate-ann`` directory under RUNS (manifest.json,
  summary.json); ``warm-start``: every ``warm*.parquet`` under RUNS (``mplcli bench
  warm-start -o``). These two are merged row by row: a row whose first cell names a
  directory or file found again is replaced, new ones are appended, the others are kept.

Without ``--write`` the regenerated page is printed. Standard library, pandas and mplcli.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

from mplcli.campaign.reader import read_campaign

ROOT = Path(__file__).resolve().parent.parent
GO = 3.718  # the decks' weight-to-mass factor: propellant weight [N] / GO = mass [kg]
SEED_TABLE3 = ("86.8 %", "89.5 %", "93.4 %", "6.6 %", "(not reported)")


def mplcli(*args: str) -> str:
    """Run ``python -m mplcli ARGS`` and return its standard output."""
    done = subprocess.run([sys.executable, "-m", "mplcli", *args], cwd=ROOT, check=True,
                          capture_output=True, text=True)  # fmt: skip
    return done.stdout


def machine(what: str = "Measured") -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return (f"{what} {datetime.date.today().isoformat()} by `scripts/results.py` on "
            f"{platform.platform()}, {os.cpu_count()} CPUs, load average {load}.")  # fmt: skip


def bench(name: str) -> str:
    header = machine()
    out = mplcli("bench", name).rstrip("\n")
    return f"{header}\n\n```\n$ mplcli bench {name}\n{out}\n```\n"


def pct(share: float, count: int | None = None) -> str:
    return f"{share:.1f} %" + ("" if count is None else f" ({count})")


def span(values: pd.Series, unit: str, digits: int = 2) -> str:
    return f"{values.min():.{digits}f}-{values.max():.{digits}f} {unit}"


def km(metres: float) -> str:
    return f"{metres / 1000:.2f} km" if abs(metres) >= 1000 else f"{metres:.1f} m"


def campaign_table(run: Path) -> str | None:
    if not (run / "manifest.json").is_file() or not (run / "results.parquet").is_file():
        return None
    s = json.loads(mplcli("report", str(run.resolve()), "--json"))
    rows = {r["criterion"]: r for r in s["table3"]}
    cells = [pct(r["share_pct"], r["count"]) for r in rows.values()]
    n = s["run"]["states"]
    out = ["| states | ≤ 10 m | ≤ 100 m | ≤ 1 km | > 1 km | soft landing: ≤ 10 m at ≤ 1 m/s |",
           "|---|---|---|---|---|---|",
           f"| all {n} states | {' | '.join(cells)} | "
           f"{pct(s['soft_landing']['share_pct'], s['soft_landing']['count'])} |"]  # fmt: skip
    among = s.get("reachable")
    if among:
        m = int(among["states"])
        near = round(among["within_10m_pct"] * m / 100)
        out.append(f"| the {m} not out of reach | {pct(among['within_10m_pct'], near)} | – | – "
                   f"| – | {pct(among['soft_pct'], int(among['soft']))} |")  # fmt: skip
    out.append(f"| seed, Table 3 (76 states) | {' | '.join(SEED_TABLE3)} |")
    res = pd.read_parquet(run / "results.parquet")
    r = s["run"]
    wall = r.get("wall_seconds_last_run")
    out += ["", f"- optimize: {r['evaluations_total']:,} trajectories"
            + (f"; wall time {wall:.1f} s" if wall else "")
            + f"; {res['seconds'].mean():.1f} s per state on average "
            f"({span(res['seconds'], 's', 1)}); best deck from the polish: "
            f"{_polished(res)}."]  # fmt: skip
    goal = res[(res["miss_distance_m"] <= 10.0) & (res["touchdown_speed_mps"] <= 1.0)]
    if len(goal):
        kg = goal["propellant_used_n"] / GO
        out.append(f"- the {len(goal)} states landed softly within 10 m: touchdown "
                   f"{span(goal['touchdown_speed_mps'], 'm/s')} (median "
                   f"{goal['touchdown_speed_mps'].median():.2f}), miss ≤ "
                   f"{goal['miss_distance_m'].max():.1f} m, propellant {span(kg, 'kg', 0)} "
                   f"(median {kg.median():.0f} kg).")  # fmt: skip
    out += ["", machine(f"Rebuilt from `{run}`")]
    return "\n".join(out) + "\n"


def reach_table(run: Path) -> str | None:
    if not (run / "reach.parquet").is_file():
        return None
    reach = pd.read_parquet(run / "reach.parquet")
    out = [
        "| verdict | states | closest admissible touchdown | target along the handoff "
        "velocity | chute carry before the earliest firewire |",
        "|---|---|---|---|---|",
    ]
    for verdict, g in reach.groupby("verdict", sort=True):
        miss = g["relaxed_miss_m"]
        ahead = g["target_ahead_m"] / 1000
        where = (
            f"{-ahead.max():.1f}-{-ahead.min():.1f} km behind"
            if (ahead < 0).all()
            else f"{ahead.min():+.1f} to {ahead.max():+.1f} km (negative: behind)"
        )
        out.append(f"| {verdict} | {len(g)} | {km(miss.min())}-{km(miss.max())} | {where} | "
                   f"{span(g['firewire_ahead_m'] / 1000, 'km', 1)} |")  # fmt: skip
    return "\n".join(out) + "\n"


def generator_rows(runs: Path) -> dict[str, str]:
    rows = {}
    for manifest in sorted(runs.rglob("manifest.json")):
        d = manifest.parent
        try:
            m = json.loads(manifest.read_text())
            s = json.loads((d / "summary.json").read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if m.get("kind") != "mplcli evaluate-ann":
            continue
        t = s["miss_table_percent"]
        key = f"`{d}`: {s['kind']} `{m.get('model_path', '?')}`"
        cells = [key, str(s["states"]), *(pct(v) for v in t.values()),
                 f"{s['miss_m']['median']:,.1f} m",
                 f"{s['touchdown_speed_mps']['median']:.1f} m/s",
                 pct(s["touchdown_speed_mps"]["percent_le_5"])]  # fmt: skip
        rows[key] = "| " + " | ".join(cells) + " |"
    return rows


def warm_rows(runs: Path) -> dict[str, str]:
    rows = {}
    for path in sorted(runs.rglob("warm*.parquet")):
        try:
            t = pd.read_parquet(path)
            cold = t["cold_evaluations"].astype(float).fillna(t["cold_budget"].astype(float))
            warm = t["warm_evaluations"].astype(float).fillna(t["warm_budget"].astype(float))
        except (OSError, KeyError, ValueError):
            continue
        both = t["cold_evaluations"].notna() & t["warm_evaluations"].notna()
        per_state = (cold[both] / warm[both]).median() if both.any() else float("nan")
        key = f"`{path}`"
        reached = (f"{100 * t['cold_evaluations'].notna().mean():.0f} % / "
                   f"{100 * t['warm_evaluations'].notna().mean():.0f} %")  # fmt: skip
        cells = [key, str(len(t)), reached, f"{cold.median():,.0f} / {warm.median():,.0f}",
                 f"{cold.median() / max(warm.median(), 1.0):.3g}",
                 f"{cold.mean():,.0f} / {warm.mean():,.0f}",
                 f"{cold.mean() / max(warm.mean(), 1.0):.3g}", f"{per_state:.3g}"]  # fmt: skip
        rows[key] = "| " + " | ".join(cells) + " |"
    return rows


def validation_table(runs: Path) -> str | None:
    """Tables 4 and 6: ``mplcli validation 1|2 -o RUNS/val1|val2`` summaries."""
    found = [(k, runs / f"val{k}" / "summary.json") for k in (1, 2)]
    found = [(k, f) for k, f in found if f.is_file()]
    if not found:
        return None
    lines = [machine(), "",
             "| problem | controller | targets | excluded | within 100 m, all targets "
             "| within 100 m, reachable | median | max | the seed |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for k, path in found:
        s = json.loads(path.read_text(encoding="utf-8"))
        for name, c in s["controllers"].items():
            all_pct = 100.0 * c["hits"] / max(c["targets"], 1)
            lines.append(
                f"| {k} | {name} | {c['targets']} | {c['excluded']} "
                f"| {pct(all_pct, c['hits'])} | {pct(c['share_within_pct'])} "
                f"| {c['median_distance_m']:.1f} m | {c['max_distance_m']:.1f} m "
                f"| {s['seed_share_pct']:.1f} % |"
            )
    cmd = ", ".join(f"`mplcli validation {k} -o runs/val{k} --seed 0`" for k, _ in found)
    lines += ["", f"Commands: {cmd}. An excluded target lies off the reachable track that "
              "the sweep of the only control over its whole range flies (the report gives "
              "each one's distance); under \"all targets\" it counts as a miss."]  # fmt: skip
    return "\n".join(lines) + "\n"


def closedloop_table(runs: Path) -> str | None:
    """``mplcli closed-loop`` runs: every RUNS/cl/*/report.json, one row per guidance."""
    reports = sorted((runs / "cl").glob("*/report.json")) if (runs / "cl").is_dir() else []
    if not reports:
        return None
    lines = [machine(), "",
             "| run | guidance | fire-wire | cases | navigation | ≤ 100 m | ≤ 10 m | ≤ 1 m/s "
             "| ≤ 100 m and ≤ 1 m/s | ≤ 10 m and ≤ 1 m/s | median miss | 99 % | worst "
             "| propellant mean, max (N) | ran dry (≤ 0.5 N left) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for path in reports:
        r = json.loads(path.read_text(encoding="utf-8"))
        manifest = json.loads((path.parent / "manifest.json").read_text(encoding="utf-8"))
        nav = manifest.get("dispersions", "bundled")
        table = pd.read_parquet(path.parent / "results.parquet")
        for name, g in r["guidance"].items():
            if "[" in name:
                continue  # a --compare guidance: its own directory has its row
            m, prop = g["miss_m"], g["propellant_used_n"]
            gm = path.parent / "guidance" / name / "manifest.json"
            params = (json.loads(gm.read_text(encoding="utf-8")).get("identity", {})
                      .get("params", {}) if gm.is_file() else {})  # fmt: skip
            fire = ("controls' t1" if "firewire_s" not in params
                    else f"{params['firewire_s']:g} s")  # fmt: skip
            if name == "open":
                fire = "controls' t1"
            rows = table[table["guidance"] == name]
            soft = (rows["miss_m"] <= 100.0) & (rows["touchdown_speed_mps"] <= 1.0)
            both = f"{100.0 * soft.mean():.1f} %"
            dry = int((rows["propellant_left_n"] <= 0.5).sum())
            lines.append(
                f"| {path.parent.name} | {name} | {fire} | {g['cases']} | {nav} "
                f"| {g['percent_within_100m']:.1f} % | {g['percent_within_10m']:.1f} % "
                f"| {g['percent_at_most_1mps']:.1f} % | {both} "
                f"| {g['percent_within_10m_and_1mps']:.1f} % "
                f"| {m['median']:.1f} m | {m['p99']:.0f} m | {m['max']:.0f} m "
                f"| {prop['mean']:.0f}, {prop['max']:.0f} | {dry} |"
            )
    return "\n".join(lines) + "\n"


def hazards_table(runs: Path) -> str | None:
    """``mplcli closed-loop --terrain`` runs with and without ``--hazard-avoid``: every
    RUNS/hz/*/results.parquet (with manifest.json, and coverage.json from
    scripts/hazard_coverage.py), a row per guidance; each figure over all cases and over
    those that reached touchdown through the deck's events (status ok)."""
    runs_hz = sorted((runs / "hz").glob("*/results.parquet")) if (runs / "hz").is_dir() else []
    if not runs_hz:
        return None
    lines = [machine(), "",
             "| run | guidance | cases (ended ok) | navigation | hazard margin "
             "| hazards in the ellipse | on safe ground: all, ended ok "
             "| ≤ 10 m of the target flown to: all, ended ok | ≤ 1 m/s | retargeted "
             "| median retarget: all, moved | largest retarget | no safe spot reachable (ended ok) "
             "| propellant mean, max (N) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for path in runs_hz:
        manifest = json.loads((path.parent / "manifest.json").read_text(encoding="utf-8"))
        nav = manifest.get("dispersions", "bundled")
        nav = nav if nav == "bundled" else f"`{Path(nav).name}`"
        margin = manifest.get("identity", {}).get("hazards", {}).get("margin_m")
        cov_path = path.parent / "coverage.json"
        cov = json.loads(cov_path.read_text(encoding="utf-8")) if cov_path.is_file() else {}
        coverage = "–"
        if cov.get("coverage_mean") is not None:
            e = cov["ellipse"]
            coverage = (f"{100.0 * cov['coverage_mean']:.1f} % ({e['semi_major_m']:.1f} x "
                        f"{e['semi_minor_m']:.1f} m)")  # fmt: skip
        table = pd.read_parquet(path)
        if "on_hazard" not in table:
            continue
        for name in sorted({str(g) for g in table["guidance"]}, key=lambda g: (len(g), g)):
            rows = table[table["guidance"] == name]
            ok = rows["status"] == "ok"
            safe = rows["on_hazard"] == 0.0
            near = rows["miss_m"] <= 10.0
            moved = rows["retarget_m"]
            avoid = bool(moved.notna().any())

            def share(mask: pd.Series, among: pd.Series | None = None) -> str:
                sel = mask if among is None else mask[among]
                return f"{100.0 * sel.mean():.1f} %" if len(sel) else "–"

            finite = moved.dropna()
            medians = (f"{finite.median():.1f} m, {finite[finite > 0].median():.1f} m"
                       if avoid else "–")  # fmt: skip
            prop = rows["propellant_used_n"]
            lines.append(
                f"| {path.parent.name} | {name} | {len(rows)} ({int(ok.sum())}) | {nav} "
                f"| {'–' if margin is None else f'{margin:g} m'} | {coverage} "
                f"| {share(safe)}, {share(safe, ok)} | {share(near)}, {share(near, ok)} "
                f"| {share(rows['touchdown_speed_mps'] <= 1.0)} "
                f"| {share(moved.fillna(0.0) > 0.0) if avoid else '–'} | {medians} "
                f"| {f'{finite.max():.0f} m' if avoid else '–'} "
                f"| {int(moved[ok].isna().sum()) if avoid else '–'} "
                f"| {prop.mean():.0f}, {prop.max():.0f} |"
            )
    return "\n".join(lines) + "\n"


def _integrator(run: Path) -> int:
    manifest = json.loads((run / "manifest.json").read_text(encoding="utf-8"))
    return int(manifest.get("config", {}).get("flight", {}).get("integrator", 1))


def _polished(results: pd.DataFrame) -> str:
    """How many states' best decks came from a polish attempt (``[polish]``)."""
    if "polished" not in results or not (results["polish_attempts"] > 0).any():
        return "off"
    return f"{int(results['polished'].sum())} of {len(results)}"


def wholeset_table(runs: Path) -> str | None:
    """Campaigns over the bundled Monte Carlo set: every RUNS/c2001/*/ campaign, a row each
    (``mplcli report --json``; a campaign still running or stopped counts the states done)."""
    top = runs / "c2001"
    found = top.glob("*/manifest.json") if top.is_dir() else []
    dirs = sorted(m.parent for m in found)
    if not dirs:
        return None
    lines = [machine(), "",
             "| campaign | states done | integrator (npc(2)) | goal: ≤ 1 m, ≤ 1 m/s | ≤ 10 m "
             "| soft landing: ≤ 10 m at ≤ 1 m/s | trajectories per state (mean, median) "
             "| state seconds per state (mean) | best from the polish | wall |",
             "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for run in dirs:
        s = json.loads(mplcli("report", str(run.resolve()), "--json"))
        r = s["run"]
        res = read_campaign(run).results  # the states done, also while it runs
        done = f"{r['states']} of {r['expected']}" + (" (partial)" if r["partial"] else "")
        near = next(row for row in s["table3"] if row["criterion"] == "<= 10 m")
        wall = r.get("wall_seconds_last_run")
        code = _integrator(run)
        method = "RK4, dt 0.1 s" if code == 1 else "Dormand-Prince"
        lines.append(
            f"| {run.name} | {done} | {code} ({method}) "
            f"| {pct(s['goal']['share_pct'], s['goal']['count'])} "
            f"| {pct(near['share_pct'], near['count'])} "
            f"| {pct(s['soft_landing']['share_pct'], s['soft_landing']['count'])} "
            f"| {res['evaluations'].mean():,.0f}, {res['evaluations'].median():,.0f} "
            f"| {res['seconds'].mean():.1f} s | {_polished(res)} "
            f"| {'–' if not wall or r['partial'] else f'{wall / 60:.0f} min'} |"
        )
    return "\n".join(lines) + "\n"


def merged(block: str, rows: dict[str, str]) -> str:
    """``block`` (a Markdown table, maybe with text around it) with ``rows`` replacing the
    rows of the same first cell and the new ones appended after its last row."""
    lines = block.rstrip("\n").split("\n")
    table = [i for i, line in enumerate(lines) if line.startswith("|")]
    if len(table) < 2:
        return block
    todo = dict(rows)
    for i in table[2:]:
        key = lines[i].split("|")[1].strip()
        if key in todo:
            lines[i] = todo.pop(key)
    end = table[-1] + 1
    lines[end:end] = list(todo.values())
    return "\n".join(lines) + "\n"


def splice(text: str, name: str, body: str) -> str:
    pattern = re.compile(rf"(<!-- BEGIN table:{re.escape(name)} -->\n)(.*?)(<!-- END table:"
                         rf"{re.escape(name)} -->)", re.S)  # fmt: skip
    if not pattern.search(text):
        print(f"results.py: no table:{name} markers; skipped", file=sys.stderr)
        return text
    return pattern.sub(lambda m: m.group(1) + body + m.group(3), text, count=1)


def timing_table(path: Path) -> str | None:
    """The README's two commands, timed by ``scripts/timing.sh`` (its JSON record)."""
    if not path.is_file():
        return None
    t = json.loads(path.read_text(encoding="utf-8"))
    out = ["| README command | wall time | exit | load average while it ran (mean, max) |",
           "|---|---|---|---|"]  # fmt: skip
    for c in t["commands"]:
        minutes, seconds = divmod(round(c["wall_s"]), 60)
        load = "–" if c["load_mean"] is None else f"{c['load_mean']:.1f}, {c['load_max']:.1f}"
        out.append(f"| `{c['command']}` | {minutes} min {seconds:02d} s | {c['exit']} | {load} |")
    out += ["", f"Measured {t['date'][:10]} by `scripts/timing.sh` at commit {t['commit']}: each "
            f"command in a clean clone and a new virtual environment, on {t['cpus']} × "
            f"{t['cpu']}, {t['memory_gib']} GiB, Python {t['python']} (pip's download cache "
            "warm)."]  # fmt: skip
    return "\n".join(out) + "\n"


def block(text: str, name: str) -> str:
    m = re.search(rf"<!-- BEGIN table:{re.escape(name)} -->\n(.*?)<!-- END table:", text, re.S)
    return m.group(1) if m else ""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=Path, default=Path("runs"), help="run directories [runs]")
    p.add_argument("--write", type=Path, help="update this file in place (else print)")
    p.add_argument("--bench", nargs="*", choices=["engine", "pso"],
                   help="also run these benchmarks (no name: both)")  # fmt: skip
    p.add_argument("--campaign", type=Path, help="campaign directory [RUNS/full/campaign]")
    p.add_argument("--timing", type=Path, help="scripts/timing.sh's record [RUNS/timing.json]")
    a = p.parse_args(argv)
    source = a.write or ROOT / "docs" / "results.md"
    text = source.read_text(encoding="utf-8")
    rebuilt = []
    for name in [] if a.bench is None else a.bench or ["engine", "pso"]:
        text = splice(text, name, bench(name))
        rebuilt.append(name)
    run = a.campaign or a.runs / "full" / "campaign"
    for name, make in (("campaign", campaign_table), ("reach", reach_table)):
        body = make(run)
        if body is not None:
            text = splice(text, name, body)
            rebuilt.append(name)
    body = timing_table(a.timing or a.runs / "timing.json")
    if body is not None:
        text = splice(text, "timing", body)
        rebuilt.append("timing")
    body = validation_table(a.runs)
    if body is not None:
        text = splice(text, "validation", body)
        rebuilt.append("validation")
    body = closedloop_table(a.runs)
    if body is not None:
        text = splice(text, "closed-loop", body)
        rebuilt.append("closed-loop")
    body = hazards_table(a.runs)
    if body is not None:
        text = splice(text, "hazards", body)
        rebuilt.append("hazards")
    if (a.runs / "scenarios" / "manifest.json").is_file():
        from _scenarios_table import scenarios_table  # scripts/, beside this file

        text = splice(text, "scenarios", machine() + "\n\n" + scenarios_table(a.runs / "scenarios"))
        rebuilt.append("scenarios")
    body = wholeset_table(a.runs)
    if body is not None:
        text = splice(text, "whole-set", body)
        rebuilt.append("whole-set")
    for name, rows in (("generators", generator_rows), ("warm-start", warm_rows)):
        found = rows(a.runs) if a.runs.is_dir() else {}
        if found:
            text = splice(text, name, merged(block(text, name), found))
            rebuilt.append(f"{name} ({len(found)} rows)")
    print("results.py: rebuilt " + (", ".join(rebuilt) or "nothing (no inputs found)"),
          file=sys.stderr)  # fmt: skip
    if a.write:
        a.write.write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
