"""Blender tests are collected only where the bpy module is installed."""

import importlib.util

if importlib.util.find_spec("bpy") is None:
    collect_ignore_glob = ["test_*.py"]
