"""``blender -c prt_bake scene.blend --mode shadowed …``: the batch bake as an extension command.

Every installed copy of the extension has it (no path to a script needed); it takes exactly
the options of ``operators/batch.py`` (which it runs) and returns 0, or 1 after one line
``prt-bake: error: …``.
"""

import sys
import tempfile
from pathlib import Path

import bpy

from . import batch

COMMAND = "prt_bake"
_handle = None


def execute(argv) -> int:
    with tempfile.TemporaryDirectory(prefix="prt_cli_") as user_dir:
        try:
            return batch.run(list(argv), Path(user_dir))
        except batch.BatchError as exc:
            print(f"prt-bake: error: {exc}", file=sys.stderr)
            return 1


def register():
    global _handle
    if _handle is None and hasattr(bpy.utils, "register_cli_command"):
        _handle = bpy.utils.register_cli_command(COMMAND, execute)


def unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
