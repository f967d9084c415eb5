"""The hard-case table of docs/hard-cases.md is the one the tests' docstrings generate (it cannot drift)."""

from pathlib import Path

import hard_case_table

PAGE = Path(__file__).resolve().parents[2] / "docs" / "hard-cases.md"


def test_the_hard_case_table_matches_the_tests():
    assert hard_case_table.table() in PAGE.read_text()
    assert hard_case_table.summary() in PAGE.read_text()  # the count too (it had drifted: 66 for 74)
