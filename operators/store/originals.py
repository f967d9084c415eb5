"""PRT material copies and the user's originals they stand in for.

A PRT copy (made by *Use PRT in Renders*) carries two ID properties: ``prt_copy`` (True) and,
when the slot held a material, ``prt_original`` — a real ID reference to it, which counts as
a user, so the original survives save and reload, renames, append and duplication while PRT
shading is in use, and a file opened without the add-on still holds it. Files written by
0.1 stored the original's *name* there; it is still understood.
"""

from __future__ import annotations

COPY_KEY = "prt_copy"
ORIGINAL_KEY = "prt_original"


def is_prt_copy(material) -> bool:
    return material is not None and (COPY_KEY in material or ORIGINAL_KEY in material)


def original_of(material):
    """The user's material a PRT copy replaced (None for an empty slot); ``material`` itself
    when it is not a PRT copy."""
    if not is_prt_copy(material):
        return material
    original = material.get(ORIGINAL_KEY)
    if isinstance(original, str):  # a 0.1 file: the original by name
        import bpy

        return bpy.data.materials.get(original) if original else None
    return original


def mark_copy(copy, original) -> None:
    copy[COPY_KEY] = True
    if original is not None:
        copy[ORIGINAL_KEY] = original
