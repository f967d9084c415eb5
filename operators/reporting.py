"""Every operator reports its failures: no traceback ever reaches the user.

:func:`report_errors` wraps an operator class's ``execute``: a ``ValueError`` (our refusals)
is reported as it is, any other exception as "<label> failed: <type>: <message>", and the
operator is cancelled. ``operators.register`` applies it to every operator class.
"""

import functools


class PlanNote(str):
    """A note on what the bake will simulate ("Ground: bounces light onto …"): reported as
    information, where every other note is a warning (``level`` tells which)."""

    level = "info"


def note_level(note) -> str:
    """``"INFO"`` for a :class:`PlanNote`, ``"WARNING"`` for any other note."""
    return "INFO" if getattr(note, "level", "") == "info" else "WARNING"


def report_errors(cls):
    execute = cls.__dict__.get("execute")
    if execute is None or getattr(execute, "_prt_reported", False):
        return cls

    @functools.wraps(execute)
    def guarded(self, context):
        try:
            return execute(self, context)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
        except Exception as exc:  # noqa: BLE001 — reported, never a traceback
            self.report({"ERROR"}, f"{cls.bl_label} failed: {type(exc).__name__}: {exc}")
        return {"CANCELLED"}

    guarded._prt_reported = True
    cls.execute = guarded
    return cls
