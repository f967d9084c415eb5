"""The README's hard-case table is the one the tests' docstrings generate (it cannot drift)."""

from pathlib import Path

import hard_case_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_hard_case_table_matches_the_tests():
    assert hard_case_table.table() in README.read_text()
