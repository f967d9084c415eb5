"""The manifest passes Blender's own extension validator."""

import subprocess
import sys
from pathlib import Path

import bpy

ROOT = Path(__file__).resolve().parents[2]


def _blender_ext_cli() -> Path:
    scripts = Path(bpy.utils.resource_path("LOCAL")) / "scripts"
    return scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"


def test_manifest_validates():
    cli = _blender_ext_cli()
    assert cli.exists(), cli
    run = subprocess.run([sys.executable, str(cli), "validate", str(ROOT)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Success" in run.stdout or "valid" in run.stdout.lower(), run.stdout


def test_manifest_fields():
    import tomllib

    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert manifest["id"] == "prt_bake"
    assert manifest["blender_version_min"] == "4.2.0"
    assert manifest["license"][0].startswith("SPDX:GPL-")
    assert set(manifest["platforms"]) >= {"linux-x64", "windows-x64", "macos-arm64", "macos-x64"}
