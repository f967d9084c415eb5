"""Print the hard-case table of docs/hard-cases.md from the docstrings of tests/hard_cases/ (H…, B…, C…, V…).

    python scripts/hard_case_table.py            # the table, in number order
    python scripts/hard_case_table.py --write    # … written into docs/hard-cases.md
A test checks that docs/hard-cases.md holds exactly this table, so the page cannot drift from
the tests that guard it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = re.compile(r"^([HBCV])(\d+)(?: \([^)]*\))?: (.*)$", re.S)
ORDER = "HBCV"  # hard cases, bad input, contacts, visibility


def cases() -> list:
    """``(tag, text)`` for every numbered case, sorted (H, B, C, V; by number)."""
    found = {}
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                doc = ast.get_docstring(node) or ""
                match = CASE.match(doc)
                if match:
                    text = " ".join(match.group(3).split())
                    found[(match.group(1), int(match.group(2)))] = text
    order = sorted(found, key=lambda k: (ORDER.index(k[0]), k[1]))
    return [(f"{k[0]}{k[1]:02d}", found[k]) for k in order]


def table() -> str:
    rows = ["| # | guards against — and the tolerance asserted |", "|---|---|"]
    rows += [f"| {tag} | {text.replace('|', '/')} |" for tag, text in cases()]
    return "\n".join(rows)


def summary() -> str:
    """The page's count of the cases (its first sentence), from the same docstrings."""
    tags = [tag for tag, _ in cases()]
    count = {kind: sum(t.startswith(kind) for t in tags) for kind in ORDER}
    last = max((t for t in tags if t.startswith("H")), default="H00")
    return (f"{count['H']} hard cases (H01–H26 the numeric core, several parametrised, two property-based with "
            f"hypothesis; H27–{last} scenes built as artists build them: mirrored and instanced objects, far from "
            "the origin, Light Path Worlds, re-bakes, stale bakes, materials and Worlds kept, hard edges, joins, "
            f"duplicates, reloads, and what the generated-scene suite found), {count['B']} bad-input cases through "
            f"the operators and the batch script (B), {count['C']} contact cases (C) and {count['V']} visibility "
            "cases (V).")


PAGE = ROOT / "docs" / "hard-cases.md"
HEADER = "| # | guards against — and the tolerance asserted |"
INTRO = "## Hard cases (`tests/hard_cases/`)\n\n"


def write_page() -> None:
    """Put the current count and table into docs/hard-cases.md (in place of the ones there)."""
    text = PAGE.read_text()
    first = text.index(INTRO) + len(INTRO)
    sentence_end = text.index(" The table is generated", first)
    text = text[:first] + summary() + text[sentence_end:]
    start = text.index(HEADER)
    end = text.find("\n\n", start)
    PAGE.write_text(text[:start] + table() + (text[end:] if end >= 0 else "\n"))


if __name__ == "__main__":
    import sys

    if "--write" in sys.argv:
        write_page()
    else:
        print(table())
