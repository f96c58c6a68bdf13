"""The README's deck-variable reference, generated from the registry so it cannot drift.

``python -m mplcli.deck.reference`` prints it; ``--write README.md`` replaces the text
between the ``<!-- BEGIN VARIABLE REFERENCE -->`` and ``<!-- END VARIABLE REFERENCE -->``
markers. A test fails when the README's copy differs from what the registry generates.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mplcli.deck.registry import MULTIPLIERS, NPC_FLAGS, TABLES, VARIABLES

BEGIN = "<!-- BEGIN VARIABLE REFERENCE (generated: python -m mplcli.deck.reference) -->"
END = "<!-- END VARIABLE REFERENCE -->"


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|")


def reference_markdown() -> str:
    """Markdown tables of every variable, table, multiplier and npc flag."""
    out: list[str] = []
    sections: dict[str, list] = {}
    for var in VARIABLES.values():
        sections.setdefault(var.section, []).append(var)
    for section, variables in sections.items():
        out += [
            f"#### {section}",
            "",
            "| name | type | shape | unit | default | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for v in variables:
            shape = "scalar" if not v.is_array else f"({v.size})"
            default = "-" if v.default is None else repr(v.default)
            role = "" if v.role == "input" else f" *({v.role})*"
            out.append(
                f"| `{v.name}` | {v.type} | {shape} | {_cell(v.unit)} | "
                f"{_cell(default)} | {_cell(v.description)}{role} |"
            )
        out.append("")
    out += ["#### Tables (`$tab` / `$stab`)", "", "| table | unit | meaning |", "|---|---|---|"]
    out += [f"| `{t.name}` | {_cell(t.unit)} | {_cell(t.description)} |" for t in TABLES.values()]
    out += ["", "#### Multipliers (`$tblmlt`)", "", "| name | meaning |", "|---|---|"]
    out += [f"| `{k}` | {_cell(v)} |" for k, v in MULTIPLIERS.items()]
    out += ["", "#### npc flags", "", "| flag | meaning |", "|---|---|"]
    out += [f"| `npc({k})` | {_cell(v)} |" for k, v in sorted(NPC_FLAGS.items())]
    return "\n".join(out) + "\n"


def spliced(readme: str) -> str:
    """``readme`` with the reference between the markers replaced by a fresh one."""
    start, end = readme.find(BEGIN), readme.find(END)
    if start < 0 or end < start:
        raise ValueError("README has no variable-reference markers")
    return readme[: start + len(BEGIN)] + "\n\n" + reference_markdown() + "\n" + readme[end:]


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "--write":
        path = Path(argv[1])
        path.write_text(spliced(path.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    sys.stdout.write(reference_markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
