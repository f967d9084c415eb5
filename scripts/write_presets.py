"""Write the shipped Blender preset files from the one table (``prt_addon.settings.PRESETS``).

    PYTHONPATH=. python scripts/write_presets.py
"""

from pathlib import Path

from prt_addon.settings import PRESETS, preset_text

FOLDER = Path(__file__).resolve().parents[1] / "presets" / "prt_bake" / "bake"


def expected() -> dict:
    """File name → text of every shipped preset."""
    return {f"{name}.py": preset_text(values) for name, (_, values) in PRESETS.items()}


def main():
    FOLDER.mkdir(parents=True, exist_ok=True)
    for name, text in expected().items():
        (FOLDER / name).write_text(text)
        print(FOLDER / name)


if __name__ == "__main__":
    main()
