"""The shipped Blender preset files are the ones the settings table generates (they cannot drift)."""

from pathlib import Path

import write_presets


def test_shipped_presets_are_generated_from_the_table():
    shipped = {p.name: p.read_text() for p in Path(write_presets.FOLDER).glob("*.py")}
    assert shipped == write_presets.expected()  # scripts/write_presets.py rewrites them
