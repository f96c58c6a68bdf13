"""The README's variable reference is the registry's, and its commands are real."""

from __future__ import annotations

from pathlib import Path

from mplcli.deck.reference import BEGIN, END, spliced

README = Path(__file__).resolve().parent.parent / "README.md"


def test_variable_reference_is_generated_from_the_registry() -> None:
    text = README.read_text(encoding="utf-8")
    assert BEGIN in text and END in text
    assert spliced(text) == text, "run: python -m mplcli.deck.reference --write README.md"


def test_ci_runs_the_readme_test_command() -> None:
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    test_line = next(line for line in ci if "pytest" in line)
    assert test_line.strip() in README.read_text(encoding="utf-8")
