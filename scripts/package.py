"""`make package`: build the extension zips with Blender's own builder, embreex wheels bundled.

1. Stage the tracked extension files in ``out/package/stage/prt_bake`` (git's file list, so
   nothing untracked or ignored slips in).
2. Download the unmodified embreex wheels for CPython 3.11 (Blender 4.2–5.0) and 3.13
   (Blender ≥ 5.1) on linux-x64, macos-arm64, macos-x64 and windows-x64 from PyPI
   (numpy is never bundled: Blender ships it).
3. List them in the staged manifest's ``wheels`` and run
   ``blender_ext.py build --split-platforms``, then ``blender_ext.py validate`` on each zip.

Prints the zips and their sizes; exits non-zero with the reason on any failure.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EMBREEX = "embreex==4.4.0.post1"
PLATFORMS = {  # Blender platform → pip --platform tags to try (newest first)
    "linux-x64": ["manylinux_2_28_x86_64"],
    "macos-arm64": ["macosx_13_0_arm64"],
    "macos-x64": ["macosx_13_0_x86_64"],
    "windows-x64": ["win_amd64"],
}
PYTHONS = ("311", "313")


def blender_ext() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("package: the bpy module is needed for Blender's extension builder (make package installs it)")
    base = Path(list(spec.submodule_search_locations)[0])
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        sys.exit(f"package: blender_ext.py not found under {base}")
    return found[-1]


def stage(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def download_wheels(dest: Path) -> list:
    wheels = dest / "wheels"
    wheels.mkdir(exist_ok=True)
    for platform, tags in PLATFORMS.items():
        for py in PYTHONS:
            before = set(wheels.iterdir())
            for tag in tags:
                run = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:",
                                      "--platform", tag, "--python-version", py, "-d", str(wheels), EMBREEX, "-q"],
                                     capture_output=True, text=True)
                if run.returncode == 0:
                    break
            if set(wheels.iterdir()) == before and not any(f"cp{py}" in w.name and _matches(w.name, platform)
                                                           for w in wheels.iterdir()):
                sys.exit(f"package: no {EMBREEX} wheel for {platform} / CPython {py}: {run.stderr.strip()[-200:]}")
    return sorted(f"./wheels/{w.name}" for w in wheels.iterdir() if w.suffix == ".whl")


def _matches(name: str, platform: str) -> bool:
    return {"linux-x64": "linux", "macos-arm64": "arm64", "macos-x64": "macosx_13_0_x86_64",
            "windows-x64": "win_amd64"}[platform] in name


def write_manifest(dest: Path, wheels: list) -> None:
    manifest = dest / "blender_manifest.toml"
    lines = manifest.read_text().splitlines()
    first_table = next(i for i, ln in enumerate(lines) if ln.startswith("["))
    entry = "wheels = [\n" + "".join(f'  "{w}",\n' for w in wheels) + "]\n"
    lines.insert(first_table, entry)
    manifest.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default="out/package")
    ap.add_argument("--validate-source", action="store_true", help="only validate the checkout's manifest")
    args = ap.parse_args(argv)
    if args.validate_source:
        check = subprocess.run([sys.executable, str(blender_ext()), "validate", str(ROOT)], text=True)
        return check.returncode
    out = (ROOT / args.out).resolve()
    src = out / "stage" / "prt_bake"
    shutil.rmtree(out, ignore_errors=True)
    src.mkdir(parents=True)
    stage(src)
    wheels = download_wheels(src)
    write_manifest(src, wheels)
    cli = blender_ext()
    build = subprocess.run([sys.executable, str(cli), "build", "--split-platforms", "--source-dir", str(src),
                            "--output-dir", str(out)], capture_output=True, text=True)
    if build.returncode != 0:
        sys.exit(f"package: build failed:\n{build.stdout}\n{build.stderr}")
    zips = sorted(out.glob("*.zip"))
    if len(zips) != len(PLATFORMS):
        sys.exit(f"package: expected {len(PLATFORMS)} zips, built {[z.name for z in zips]}")
    for z in zips:
        check = subprocess.run([sys.executable, str(cli), "validate", str(z)], capture_output=True, text=True)
        if check.returncode != 0:
            sys.exit(f"package: {z.name} does not validate:\n{check.stdout}\n{check.stderr}")
        print(f"{z.name}: {z.stat().st_size / 2**20:.1f} MiB, validated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
