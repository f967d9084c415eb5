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


PAGE = ROOT / "docs" / "hard-cases.md"
HEADER = "| # | guards against — and the tolerance asserted |"


def write_page() -> None:
    """Put the current table into docs/hard-cases.md (in place of the one there)."""
    text = PAGE.read_text()
    start = text.index(HEADER)
    end = text.find("\n\n", start)
    PAGE.write_text(text[:start] + table() + (text[end:] if end >= 0 else "\n"))


if __name__ == "__main__":
    import sys

    if "--write" in sys.argv:
        write_page()
    else:
        print(table())
