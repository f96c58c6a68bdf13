"""One convention across the commands: -o/--output, --quiet, -n, --seed, --workers, --json;
every option documented; ``mplcli --help`` grouped in pipeline order with whole sentences;
the old spellings still accepted but not shown."""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

from mplcli.cli import COMMANDS, SECTIONS, cli
from mplcli.commands._options import echo_json, plain
from mplcli.commands.reach import json_row
from tests.fixtures.cli import run

#: Commands that write files (their output path is -o/--output).
WRITES = {"render", "run", "dispersions", "reduce", "optimize", "continuation", "train-ann",
          "evaluate-ann", "validation", "scenarios", "bench warm-start", "closed-loop",
          "terrain"}  # fmt: skip
#: Commands that show progress (a bar or progress lines): --quiet turns it off.
PROGRESS = {"dispersions", "optimize", "continuation", "reach", "train-ann", "evaluate-ann",
            "validation", "scenarios", "bench warm-start", "pso", "closed-loop"}  # fmt: skip
#: The old spellings, each with the one that replaced it.
OLD = {"--out": "--output", "--no-progress": "--quiet", "--n": "-n"}
#: The old spellings each command had: existing scripts keep running.
OLD_NAMES = {"optimize": {"--out"}, "continuation": {"--out"}, "validation": {"--out"},
             "evaluate-ann": {"--out", "--n", "--no-progress"}, "scenarios": {"--out", "--n"},
             "reduce": {"--n"}, "dispersions": {"--no-progress"}, "train-ann": {"--no-progress"},
             "bench warm-start": {"--n", "--no-progress"}}  # fmt: skip


def _commands() -> dict[str, click.Command]:
    """Every leaf command by its full name ("bench engine" for a bench subcommand)."""
    ctx = click.Context(cli)
    out: dict[str, click.Command] = {}
    for name in cli.list_commands(ctx):
        cmd = cli.get_command(ctx, name)
        assert cmd is not None, name
        if isinstance(cmd, click.Group):
            sub_ctx = click.Context(cmd, parent=ctx)
            for sub in cmd.list_commands(sub_ctx):
                leaf = cmd.get_command(sub_ctx, sub)
                assert leaf is not None, f"{name} {sub}"
                out[f"{name} {sub}"] = leaf
        else:
            out[name] = cmd
    return out


ALL = _commands()


def _names(cmd: click.Command) -> set[str]:
    return {o for p in cmd.params if isinstance(p, click.Option) for o in p.opts + p.secondary_opts}


def _run_help(name: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, [*name.split(), "--help"], terminal_width=100)
    return result.exit_code, result.output


def _help(name: str) -> str:
    code, out = _run_help(name)
    assert code == 0, out
    return out


def test_every_command_is_walked() -> None:
    assert set(COMMANDS) - {"bench"} <= set(ALL)
    assert {"bench engine", "bench pso", "bench warm-start"} <= set(ALL)


@pytest.mark.parametrize("name", sorted(ALL))
def test_every_option_has_help_text(name: str) -> None:
    missing = [
        "/".join(p.opts)
        for p in ALL[name].params
        if isinstance(p, click.Option) and not p.hidden and not (p.help or "").strip()
    ]
    assert not missing, f"mplcli {name}: options without help: {missing}"


@pytest.mark.parametrize("name", sorted(ALL))
def test_help_shows_no_old_spelling(name: str) -> None:
    text = _help(name).split("\nOptions:\n", 1)[1]  # the options, not the description
    names = _names(ALL[name])
    for old, new in OLD.items():
        assert not re.search(rf"(?<![\w-]){re.escape(old)}(?![\w-])", text), (name, old)
        if old in names:
            assert new in names, (name, old)


@pytest.mark.parametrize("name", sorted(OLD_NAMES))
def test_the_old_spellings_are_still_accepted(name: str) -> None:
    assert OLD_NAMES[name] <= _names(ALL[name])


@pytest.mark.parametrize("name", sorted(WRITES))
def test_commands_that_write_take_dash_o_output(name: str) -> None:
    text = _help(name)
    assert "-o, --output PATH" in text, name


@pytest.mark.parametrize("name", sorted(PROGRESS))
def test_commands_that_show_progress_take_quiet(name: str) -> None:
    assert "--quiet" in _names(ALL[name])
    assert "--no-progress" in _names(ALL[name])  # the old spelling, hidden


@pytest.mark.parametrize("name", sorted(ALL))
def test_every_command_has_json(name: str) -> None:
    assert "--json" in _names(ALL[name]), f"mplcli {name} has no --json"


def test_count_is_dash_n_everywhere() -> None:
    for name, cmd in ALL.items():
        names = _names(cmd)
        if "--n" in names:
            assert "-n" in names, name


def test_top_help_groups_commands_in_pipeline_order_with_whole_sentences() -> None:
    code, text = _run_help("")
    assert code == 0
    headings = [line[:-1] for line in text.splitlines() if line and not line[0].isspace()
                and line.endswith(":") and not line.startswith("Usage")]  # fmt: skip
    assert headings == ["Options", "Decks", "Monte Carlo & campaign", "Generators", "Studies",
                        "Tools"]  # fmt: skip
    listed: list[tuple[str, str]] = []
    for line in text.split("Decks:", 1)[1].splitlines():
        if re.match(r"^  \S", line):
            name, _, summary = line.strip().partition(" ")
            listed.append((name, summary.strip()))
        elif re.match(r"^\s{4,}\S", line) and listed:  # a wrapped summary
            listed[-1] = (listed[-1][0], f"{listed[-1][1]} {line.strip()}")
    names = [n for n, _ in listed if n in COMMANDS]
    assert names == ["check", "render", "run", "dispersions", "reduce", "optimize",
                     "continuation", "reach", "report", "closed-loop", "train-ann",
                     "evaluate-ann", "scenarios", "validation", "terrain", "pso",
                     "bench"]  # fmt: skip
    for name, summary in listed:
        if name in COMMANDS:
            assert summary[:1].isupper() and summary.endswith("."), (name, summary)
            assert "..." not in summary, (name, summary)


def test_sections_name_every_command_once() -> None:
    names = [name for _, rows in SECTIONS for name, _, _ in rows]
    assert len(names) == len(set(names)) == len(COMMANDS)


def test_bench_help_gives_whole_sentences() -> None:
    code, text = _run_help("bench")
    assert code == 0
    body = text.split("Benchmarks:", 1)[1]
    entries = re.split(r"\n  (?=\S)", "\n" + body.strip("\n"))
    entries = [" ".join(e.split()) for e in entries if e.strip()]
    assert [e.split()[0] for e in entries] == ["engine", "pso", "warm-start"]
    assert all(e.endswith(".") and "..." not in e for e in entries), entries


def test_warm_start_help_names_first_order_models_and_bundled() -> None:
    text = " ".join(_help("optimize").split())
    assert "first-order model" in text and "'bundled'" in text


def test_plain_makes_numpy_and_non_finite_values_json() -> None:
    data = {"a": np.float64(1.5), "b": np.array([1, 2]), "c": (math.nan, math.inf),
            "d": Path("x/y"), "e": np.bool_(True)}  # fmt: skip
    assert plain(data) == {"a": 1.5, "b": [1, 2], "c": [None, None], "d": "x/y", "e": True}


def test_echo_json_is_strict_json(capsys: pytest.CaptureFixture[str]) -> None:
    echo_json({"x": float("nan"), "y": [np.int64(3)]})
    assert json.loads(capsys.readouterr().out) == {"x": None, "y": [3]}


def test_reach_rows_give_lists_as_lists() -> None:
    row = json_row({"state_id": 1, "seed_minima_m": "12.5 3e+03", "controls_at_bounds": "",
                    "verdict": "reachable"})  # fmt: skip
    assert row["seed_minima_m"] == [12.5, 3000.0] and row["controls_at_bounds"] == []
    row = json_row({"controls_at_bounds": "t5=lower aoa1=upper"})
    assert row["controls_at_bounds"] == ["t5=lower", "aoa1=upper"]


def test_check_on_a_binary_file_prints_one_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deck = tmp_path / "blob.inp"
    deck.write_bytes(bytes(range(256)) * 400)
    code, out, err = run(capsys, "check", str(deck))
    assert code == 2 and out == ""
    assert err.count(": error:") == 1 and "not a text deck" in err
    assert err.rstrip().endswith("1 error in deck") and len(err) < 500


def test_check_on_text_with_control_characters_is_not_a_deck(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deck = tmp_path / "noise.inp"
    deck.write_bytes(b"\x01\x02\x03\x04 l$gendat \x05\x06\x07\x08\n" * 50)
    code, _, err = run(capsys, "check", str(deck))
    assert code == 2 and err.count(": error:") == 1 and "not a text deck" in err


def test_check_on_a_missing_file_prints_one_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(capsys, "check", str(tmp_path / "nowhere.inp"))
    assert code == 2 and out == ""
    assert err.count(": error:") == 1 and "deck file not found" in err
    assert err.rstrip().endswith("1 error in deck")


def test_a_binary_include_is_one_error_at_the_include_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "blob.dat").write_bytes(b"\x00\xff" * 1000)
    deck = tmp_path / "d.inp"
    deck.write_text(" l$gendat\n *include 'blob.dat'\n endphs = 1,\n $\n")
    code, _, err = run(capsys, "check", str(deck))
    assert code == 2 and "not a text deck" in err
    assert f"{deck}:2:" in err and err.count("not a text deck") == 1


def test_crlf_decks_keep_their_digest(tmp_path: Path, decks_dir: Path) -> None:
    """A CRLF deck reads as its LF text, as text-mode reading gave: the same digest."""
    from mplcli.deck import load_deck

    text = (decks_dir / "generic.inp").read_text()
    deck = tmp_path / "g.inp"
    deck.write_bytes(text.replace("\n", "\r\n").encode())
    expected = hashlib.sha256(str(deck).encode() + b"\0" + text.encode() + b"\0").hexdigest()
    assert load_deck(deck).sha256 == expected


def test_campaign_options_are_checked_by_the_name_typed(tmp_path: Path) -> None:
    from mplcli.campaign.config import command_config, load_config
    from mplcli.errors import MplcliError

    with pytest.raises(MplcliError, match=r"^--particles must be >= 2, got 1$"):
        command_config(None, particles=1)
    with pytest.raises(MplcliError, match=r"^--epochs must be >= 1, got 0$"):
        command_config(None, epochs=0)
    toml = tmp_path / "c.toml"
    toml.write_text("[pso]\nepochs = 0\n")
    with pytest.raises(MplcliError, match=r"c\.toml.*\[pso\] epochs must be an integer >= 1"):
        load_config(toml)


def test_config_changes_name_the_options_that_differ() -> None:
    from mplcli.campaign.config import command_config, config_changes, load_config

    base = load_config()
    particles, epochs = base.swarm.particles, base.swarm.epochs
    other = command_config(None, particles + 1, epochs + 7)
    assert config_changes(base.to_dict(), other.to_dict()) == [
        f"--particles {particles} there, {particles + 1} here",
        f"--epochs {epochs} there, {epochs + 7} here",
    ]
    assert config_changes(base.to_dict(), base.to_dict()) == []
    seed = load_config("seed")
    changes = config_changes(base.to_dict(), seed.to_dict())
    assert changes and all(c.endswith("(--config)") and c.startswith("[") for c in changes)


def test_campaign_differences_speak_in_options() -> None:
    from mplcli.campaign.config import load_config
    from mplcli.commands._campaign import campaign_differences

    config = load_config().to_dict()
    stored = {"config": config, "seed": 0, "warm_start": None,
              "identity": {"states_count": 16, "states_sha256": "a"}}  # fmt: skip
    assert campaign_differences(stored, config, 0, (16, "a")) == []
    assert campaign_differences(stored, config, 3, (82, "b"), warm_start="fo") == [
        "--seed 0 there, 3 here",
        "16 states there, 82 here (STATES, --limit)",
        "--warm-start none there, fo here",
    ]
    assert campaign_differences(stored, config, 0, (16, "b")) == ["other states there (STATES)"]
    cont = {"count": 24, "spread": 0.01}
    stored["identity"]["continuation"] = cont
    assert campaign_differences(stored, config, 0, (16, "a"), continuation=cont) == []
    assert campaign_differences(stored, config, 0, (16, "a"),
                                continuation={**cont, "spread": 0.02}) == [
        "--spread 0.01 there, 0.02 here"
    ]  # fmt: skip
    assert "mplcli continuation there" in campaign_differences(stored, config, 0, (16, "a"))[0]


def test_check_output_may_leave_the_directory_to_the_command(tmp_path: Path) -> None:
    from mplcli.errors import MplcliError
    from mplcli.pipeline.io import check_output

    deep = tmp_path / "a" / "b" / "x.parquet"
    with pytest.raises(MplcliError, match="does not exist"):
        check_output(deep, "-o")
    assert check_output(deep, "-o", create_parent=True) == deep
    assert list(tmp_path.iterdir()) == []  # nothing created, the probe removed
    (tmp_path / "afile").write_text("x")
    with pytest.raises(MplcliError, match=r"-o .*afile.*: .*afile is a file, not a directory"):
        check_output(tmp_path / "afile" / "sub" / "x.parquet", "-o", create_parent=True)
    with pytest.raises(MplcliError, match=r"expected a \.png, \.pdf or \.svg file name"):
        check_output(tmp_path / "p.txt", "--plot", suffixes=(".png", ".pdf", ".svg"))
